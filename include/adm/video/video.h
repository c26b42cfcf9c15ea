// Video files in and out, with FFmpeg's libraries (libavformat, libavcodec, libswscale; kept out
// of this header): frames are adm::render's RGBA images. docs/vision.md "Video".
//
// Reading: any file FFmpeg demuxes and decodes (MP4/H.264, WebM/VP8/VP9, Y4M, AVI/MJPEG, ...),
// only through FFmpeg's "file" protocol (never the network), or a directory of PNG/JPEG frames.
// Writing: .mp4 (H.264 with libx264, else MPEG-4 part 2), .webm (VP9, else VP8), .avi (MJPEG),
// .y4m (raw 4:4:4), written to a temporary file and renamed into place (adm/io/atomic_file.h).
//
// FFmpeg's own log is silenced for the whole process (av_log_set_level(AV_LOG_QUIET) and a log
// callback installed on first use of this module); its last error message is kept and quoted in
// the exceptions thrown here.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "adm/render/image.h"

namespace adm::video {

struct VideoInfo {
  int width = 0, height = 0;
  double fps = 0;              ///< nominal frames per second (> 0; 30 when a file says none; ReaderOptions::folder_fps for a folder)
  std::int64_t frames = -1;    ///< frame count if the container says, else -1 (a folder: its image count)
  std::string codec;           ///< e.g. "h264"; a folder: "png", "jpeg" or "png,jpeg"
  std::string container;       ///< e.g. "mov,mp4,m4a,3gp,3g2,mj2"; "folder" for a folder
  double duration = -1;        ///< seconds, if the container says, else -1 (a folder: frames / fps)
};

struct Frame {
  render::Image image;         ///< RGBA, row 0 at the top; alpha 255 from a video file (a folder's PNG keeps its own)
  double time = 0;             ///< seconds from the first frame (presentation time stamp; index / fps without one)
  std::int64_t index = 0;      ///< 0, 1, 2, ...
};

struct ReaderOptions {
  /// The frame rate of a folder of images, frames per second, in (0, 1000].
  double folder_fps = 30;
};

/// Reads the frames of a video file or of a folder of images, in order.
///
/// A folder: its regular files named *.png, *.jpg or *.jpeg (any case; names starting with '.'
/// are skipped, other files ignored), in natural order ("f2.png" before "f10.png": runs of digits
/// compare as numbers, then names compare bytewise), frame i at time i / folder_fps. Each file
/// is told apart by its content (render::read_image). Their sizes are read from the headers when
/// the reader opens.
///
/// The constructor decodes the first frame (so a file that opens but decodes to nothing is
/// rejected there); read() returns it first. Decoding is single-threaded; a reader is used by one
/// thread at a time (separate readers are independent). Memory: one decoded frame and the
/// decoder's references (a few frames), whatever the file's length.
class VideoReader {
 public:
  /// A video file FFmpeg reads, or a directory of PNG/JPEG frames (sorted by name, natural order).
  /// \throws adm::IOError (missing/unreadable) or adm::InvalidInput (not a video, no video stream,
  ///   unsupported, empty folder, frames of differing sizes, size beyond render::kMaxImageSide, a
  ///   first frame that does not decode, folder_fps out of range) with a message naming the path
  ///   and what is wrong.
  explicit VideoReader(const std::filesystem::path& path, const ReaderOptions& options = {});
  ~VideoReader();
  VideoReader(VideoReader&&) noexcept;
  VideoReader& operator=(VideoReader&&) noexcept;
  VideoReader(const VideoReader&) = delete;
  VideoReader& operator=(const VideoReader&) = delete;

  [[nodiscard]] const VideoInfo& info() const;
  /// The next frame; false at the end. A decode error mid-stream (truncated/corrupt file) ends the
  /// stream at the last good frame and sets warning() ("PATH: truncated or corrupt after frame N:
  /// ...", N the last good frame's index). Detected: read and decode errors, packets and frames
  /// FFmpeg flags corrupt, fewer frames than the container's count or its duration says, bytes
  /// left over after the last frame of a Y4M file, a frame whose size differs from info()'s, and in
  /// a folder a frame that does not read or has another size. Frames FFmpeg flags corrupt before
  /// the first good one (a stream cut inside a group of pictures) are skipped: the first frame
  /// read then has index 0 and time 0. Never throws for the stream's content
  /// (std::bad_alloc aside). Display-rotation metadata (phones) is not applied.
  bool read(Frame& frame);
  /// Empty, or why the stream ended early (set when read() returns false).
  [[nodiscard]] const std::string& warning() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct WriterOptions {
  double fps = 30;   ///< in (0, 1000]
  /// Quality, 0 (best) .. 51 (worst): libx264's and libvpx's CRF; for mpeg4 and mjpeg the
  /// quantiser q = clamp(crf / 6, 2, 31). Ignored by .y4m (lossless).
  int crf = 20;
  /// An FFmpeg encoder's name; empty: by the extension: .mp4/.mov/.mkv -> libx264 if present else
  /// mpeg4; .webm -> libvpx-vp9 if present else libvpx; .avi -> mjpeg; .y4m -> rawvideo (the
  /// yuv4mpegpipe muxer).
  std::string codec;
  /// An FFmpeg pixel format the encoder supports ("yuv420p", "yuv444p", ...); empty: by the
  /// encoder, as below. E.g. "yuv420p" for a .y4m that Chromium's fake camera reads
  /// (--use-file-for-fake-video-capture takes 4:2:0 only).
  std::string pixel_format;
};

/// Encodes RGBA frames (alpha ignored) to a video file, frame i at time i / fps.
///
/// Pixel formats: yuv420p for libx264, libvpx*, mpeg4 and any other 4:2:0 encoder, whose width
/// and height must then be even (the constructor rejects odd ones); yuvj444p for mjpeg and yuv444p
/// for .y4m, any size (unless WriterOptions::pixel_format says otherwise). BT.601 colours, limited range (mjpeg: full range). MP4 files are written
/// with the index first (movflags +faststart), so a truncated copy still reads up to the cut.
class VideoWriter {
 public:
  /// Writes to a temporary beside `path`; close() finalises and renames it over `path` atomically
  /// (adm/io/atomic_file.h's rules); destroying an unclosed writer removes the temporary.
  /// \throws adm::InvalidInput for a size outside 1 .. render::kMaxImageSide, an odd size with a
  ///   4:2:0 encoder, an extension with no known format, an unknown or unusable encoder, options
  ///   out of range; adm::IOError if the temporary cannot be created.
  VideoWriter(const std::filesystem::path& path, int width, int height, const WriterOptions& options = {});
  ~VideoWriter();
  VideoWriter(VideoWriter&&) noexcept;
  VideoWriter& operator=(VideoWriter&&) noexcept;
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  /// Encodes the next frame. \throws InvalidInput if the size differs (or the image is invalid),
  /// adm::IOError if encoding or writing fails (the writer is then unusable: close() throws and
  /// the temporary goes with the writer), std::logic_error after close().
  void write(const render::Image& frame);
  /// Flushes the encoder, writes the trailer, syncs the temporary and renames it over `path`.
  /// \throws adm::IOError if any of that fails (the temporary is removed, `path` untouched), or
  ///   std::logic_error if already closed.
  void close();
  /// Frames written so far.
  [[nodiscard]] std::int64_t frames() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace adm::video
