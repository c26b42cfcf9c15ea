#include "adm/video/video.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/avutil.h>
#include <libavutil/imgutils.h>
#include <libavutil/log.h>
#include <libavutil/opt.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "adm/core/error.h"
#include "adm/io/atomic_file.h"

namespace adm::video {

namespace {

// ---- FFmpeg's log: silent, its last error kept for our messages -------------------------------

thread_local std::string t_last_log;

void log_callback(void*, int level, const char* format, std::va_list args) {
  if (level > AV_LOG_ERROR || format == nullptr) return;
  std::array<char, 512> line{};
  std::vsnprintf(line.data(), line.size(), format, args);
  std::string s(line.data());
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  if (!s.empty()) t_last_log = std::move(s);
}

void init_ffmpeg() {
  static std::once_flag once;
  std::call_once(once, [] {
    av_log_set_level(AV_LOG_ERROR);  // errors reach the callback, which prints nothing
    av_log_set_callback(log_callback);
  });
  t_last_log.clear();
}

// "Invalid data found when processing input (moov atom not found)".
std::string av_error(int code) {
  std::array<char, AV_ERROR_MAX_STRING_SIZE> buf{};
  if (av_strerror(code, buf.data(), buf.size()) < 0) std::snprintf(buf.data(), buf.size(), "error %d", code);
  std::string s(buf.data());
  if (!t_last_log.empty()) {
    s.append(" (").append(t_last_log).append(")");
    t_last_log.clear();
  }
  return s;
}

std::string cat(std::initializer_list<std::string_view> parts) {
  std::string s;
  for (std::string_view p : parts) s.append(p);
  return s;
}

[[noreturn]] void invalid(const std::filesystem::path& path, std::string_view what) {
  throw InvalidInput(cat({path.string(), ": ", what}));
}
[[noreturn]] void io_error(const std::filesystem::path& path, std::string_view what) {
  throw IOError(cat({path.string(), ": ", what}));
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// The SWS_CS_* coefficients of a frame's colour space (BT.601 unless it says otherwise).
int sws_colorspace(AVColorSpace cs) {
  switch (cs) {
    case AVCOL_SPC_BT709: return SWS_CS_ITU709;
    case AVCOL_SPC_FCC: return SWS_CS_FCC;
    case AVCOL_SPC_SMPTE240M: return SWS_CS_SMPTE240M;
    case AVCOL_SPC_BT2020_NCL:
    case AVCOL_SPC_BT2020_CL: return SWS_CS_BT2020;
    default: return SWS_CS_ITU601;
  }
}

bool is_jpeg_range(AVPixelFormat f) {
  return f == AV_PIX_FMT_YUVJ420P || f == AV_PIX_FMT_YUVJ422P || f == AV_PIX_FMT_YUVJ444P ||
         f == AV_PIX_FMT_YUVJ440P || f == AV_PIX_FMT_YUVJ411P;
}

constexpr int kSwsFlags = SWS_POINT | SWS_ACCURATE_RND | SWS_FULL_CHR_H_INT | SWS_FULL_CHR_H_INP | SWS_BITEXACT;

struct FormatCloser {
  void operator()(AVFormatContext* f) const { avformat_close_input(&f); }
};
struct CodecCloser {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct FrameCloser {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct PacketCloser {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct SwsCloser {
  void operator()(SwsContext* s) const { sws_freeContext(s); }
};

// ---- a folder of images -------------------------------------------------------------------------

// Natural order: runs of digits compare as numbers (then the shorter run, i.e. fewer leading
// zeros, first), everything else bytewise; ties bytewise.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  const auto digit = [](char c) { return c >= '0' && c <= '9'; };
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      std::size_t i1 = i, j1 = j;
      while (i1 < a.size() && digit(a[i1])) ++i1;
      while (j1 < b.size() && digit(b[j1])) ++j1;
      std::size_t i0 = i, j0 = j;
      while (i0 + 1 < i1 && a[i0] == '0') ++i0;
      while (j0 + 1 < j1 && b[j0] == '0') ++j0;
      const std::string_view x(a.data() + i0, i1 - i0), y(b.data() + j0, j1 - j0);
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      if (i1 - i != j1 - j) return i1 - i < j1 - j;
      i = i1;
      j = j1;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i;
      ++j;
    }
  }
  if (a.size() - i != b.size() - j) return a.size() - i < b.size() - j;
  return a < b;
}

struct ImageHeader {
  int width = 0, height = 0;
  bool png = false;
};

// The size of a PNG (its IHDR) or a JPEG (its first SOFn marker), without decoding.
std::optional<ImageHeader> read_header(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IOError(cat({file.string(), ": cannot open the file"}));
  std::array<unsigned char, 24> h{};
  in.read(reinterpret_cast<char*>(h.data()), 24);
  const auto got = static_cast<std::size_t>(in.gcount());
  static constexpr std::array<unsigned char, 8> kPng{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (got >= 24 && std::equal(kPng.begin(), kPng.end(), h.begin()) && std::memcmp(h.data() + 12, "IHDR", 4) == 0) {
    const auto be32 = [&](std::size_t k) {
      return (std::uint32_t{h[k]} << 24) | (std::uint32_t{h[k + 1]} << 16) | (std::uint32_t{h[k + 2]} << 8) | h[k + 3];
    };
    const std::uint32_t w = be32(16), hh = be32(20);
    if (w == 0 || hh == 0 || w > 1u << 30 || hh > 1u << 30) return std::nullopt;
    return ImageHeader{static_cast<int>(w), static_cast<int>(hh), true};
  }
  if (got < 3 || h[0] != 0xFF || h[1] != 0xD8 || h[2] != 0xFF) return std::nullopt;
  in.clear();
  in.seekg(2);
  // Segments: FF marker [length(2) payload]; SOF0..SOF15 but DHT (C4), JPG (C8), DAC (CC).
  for (int segments = 0; segments < 10000; ++segments) {
    int c = in.get();
    if (c != 0xFF) return std::nullopt;
    while (c == 0xFF) c = in.get();
    if (c == EOF) return std::nullopt;
    const int m = c;
    if (m == 0xD8 || m == 0x01 || (m >= 0xD0 && m <= 0xD7)) continue;
    if (m == 0xD9 || m == 0xDA) return std::nullopt;  // end, or scan data before any frame header
    const int l0 = in.get(), l1 = in.get();
    if (l1 == EOF) return std::nullopt;
    const int len = (l0 << 8) | l1;
    if (len < 2) return std::nullopt;
    if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) {
      std::array<unsigned char, 5> s{};
      in.read(reinterpret_cast<char*>(s.data()), 5);
      if (in.gcount() != 5) return std::nullopt;
      const int hh = (s[1] << 8) | s[2], w = (s[3] << 8) | s[4];
      if (w == 0 || hh == 0) return std::nullopt;
      return ImageHeader{w, hh, false};
    }
    in.seekg(len - 2, std::ios::cur);
    if (!in) return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace

// ---- the reader -----------------------------------------------------------------------------------

struct VideoReader::Impl {
  std::filesystem::path path;
  VideoInfo info;
  std::string warning;
  bool ended = false;
  std::int64_t next_index = 0;

  // A folder.
  bool folder = false;
  std::vector<std::filesystem::path> files;

  // A file.
  std::unique_ptr<AVFormatContext, FormatCloser> format;
  std::unique_ptr<AVCodecContext, CodecCloser> decoder;
  std::unique_ptr<AVFrame, FrameCloser> frame;
  std::unique_ptr<AVPacket, PacketCloser> packet;
  std::unique_ptr<SwsContext, SwsCloser> sws;
  int sws_w = 0, sws_h = 0, sws_format = -1, sws_space = -1, sws_range = -1;
  int stream = -1;
  AVRational time_base{1, 1};
  std::int64_t first_pts = AV_NOPTS_VALUE;
  double last_time = -1;
  std::int64_t last_packet_end = -1;
  bool flushing = false;
  std::string pending;  // why the input stopped early, reported once the decoder has drained
  std::optional<Frame> prefetched;
  std::int64_t skipped_leading = 0;  // corrupt frames before the first good one
  static constexpr std::int64_t kMaxLeadingCorrupt = 300;

  void open_folder(const ReaderOptions& options);
  void open_file();
  bool next_file_frame(Frame& out, std::string& error);
  bool next_folder_frame(Frame& out, std::string& error);
  bool next(Frame& out, std::string& error) { return folder ? next_folder_frame(out, error) : next_file_frame(out, error); }
  bool convert(Frame& out, std::string& error);
  void end_check();
};

void VideoReader::Impl::open_folder(const ReaderOptions& options) {
  folder = true;
  std::vector<std::string> names;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    const std::string ext = lower(it->path().extension().string());
    if (ext != ".png" && ext != ".jpg" && ext != ".jpeg") continue;
    std::error_code e2;
    if (!it->is_regular_file(e2)) continue;
    names.push_back(name);
  }
  if (ec) io_error(path, cat({"cannot list the folder: ", ec.message()}));
  if (names.empty()) invalid(path, "the folder has no frames (no *.png, *.jpg or *.jpeg file)");
  std::sort(names.begin(), names.end(), natural_less);
  bool png = false, jpeg = false;
  for (const std::string& n : names) {
    const std::filesystem::path f = path / n;
    const std::optional<ImageHeader> h = read_header(f);
    if (!h) invalid(path, cat({n, " is not a PNG or JPEG image"}));
    if (h->width > render::kMaxImageSide || h->height > render::kMaxImageSide)
      invalid(path, cat({n, " is ", std::to_string(h->width), " x ", std::to_string(h->height),
                         ", larger than ", std::to_string(render::kMaxImageSide), " on a side"}));
    if (files.empty()) {
      info.width = h->width;
      info.height = h->height;
    } else if (h->width != info.width || h->height != info.height) {
      invalid(path, cat({"frames of differing sizes: ", names.front(), " is ", std::to_string(info.width), " x ",
                         std::to_string(info.height), ", ", n, " is ", std::to_string(h->width), " x ",
                         std::to_string(h->height)}));
    }
    (h->png ? png : jpeg) = true;
    files.push_back(f);
  }
  info.fps = options.folder_fps;
  info.frames = static_cast<std::int64_t>(files.size());
  info.duration = static_cast<double>(files.size()) / info.fps;
  info.codec = png && jpeg ? "png,jpeg" : png ? "png" : "jpeg";
  info.container = "folder";
}

bool VideoReader::Impl::next_folder_frame(Frame& out, std::string& error) {
  if (next_index >= static_cast<std::int64_t>(files.size())) return false;
  const std::filesystem::path& f = files[static_cast<std::size_t>(next_index)];
  try {
    out.image = render::read_image(f);
  } catch (const std::exception& e) {
    error = e.what();
    return false;
  }
  if (out.image.width != info.width || out.image.height != info.height) {
    error = cat({f.filename().string(), " is ", std::to_string(out.image.width), " x ", std::to_string(out.image.height),
                 ", not ", std::to_string(info.width), " x ", std::to_string(info.height)});
    return false;
  }
  out.index = next_index;
  out.time = static_cast<double>(next_index) / info.fps;
  ++next_index;
  return true;
}

void VideoReader::Impl::open_file() {
  init_ffmpeg();
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) io_error(path, cat({"cannot open the file: ", std::strerror(errno)}));
  }
  AVDictionary* opts = nullptr;
  av_dict_set(&opts, "protocol_whitelist", "file", 0);
  av_dict_set(&opts, "pattern_type", "none", 0);  // image2: a '%' in a name is a name
  AVFormatContext* raw = nullptr;
  const std::string url = cat({"file:", path.string()});
  int r = avformat_open_input(&raw, url.c_str(), nullptr, &opts);
  av_dict_free(&opts);
  if (r < 0) {
    // The file opened above; FFmpeg's EIO here means data it could not make sense of (a file cut
    // inside its header), which is the input's fault, not the system's.
    if (r == AVERROR(ENOENT) || r == AVERROR(EACCES) || r == AVERROR(EPERM)) io_error(path, cat({"cannot read: ", av_error(r)}));
    invalid(path, cat({"not a video FFmpeg reads: ", av_error(r)}));
  }
  format.reset(raw);
  r = avformat_find_stream_info(format.get(), nullptr);
  if (r < 0) invalid(path, cat({"cannot read the streams: ", av_error(r)}));
  const AVCodec* codec = nullptr;
  stream = av_find_best_stream(format.get(), AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0);
  if (stream == AVERROR_STREAM_NOT_FOUND) invalid(path, "no video stream");
  if (stream < 0 || codec == nullptr) {
    const AVStream* s = nullptr;
    for (unsigned k = 0; k < format->nb_streams; ++k)
      if (format->streams[k]->codecpar->codec_type == AVMEDIA_TYPE_VIDEO) s = format->streams[k];
    invalid(path, cat({"unsupported video codec ", s ? avcodec_get_name(s->codecpar->codec_id) : "(none)",
                       ": this FFmpeg has no decoder for it"}));
  }
  AVStream* st = format->streams[stream];
  // Only our stream's packets are of interest: the demuxer may drop the others.
  for (unsigned k = 0; k < format->nb_streams; ++k)
    if (static_cast<int>(k) != stream) format->streams[k]->discard = AVDISCARD_ALL;
  const AVCodecParameters* par = st->codecpar;
  if (par->width > render::kMaxImageSide || par->height > render::kMaxImageSide)
    invalid(path, cat({"the video is ", std::to_string(par->width), " x ", std::to_string(par->height),
                       ", larger than ", std::to_string(render::kMaxImageSide), " on a side"}));
  decoder.reset(avcodec_alloc_context3(codec));
  if (!decoder) throw std::bad_alloc();
  r = avcodec_parameters_to_context(decoder.get(), par);
  if (r < 0) invalid(path, cat({"cannot set up the decoder: ", av_error(r)}));
  decoder->thread_count = 1;
  decoder->max_pixels = static_cast<std::int64_t>(render::kMaxImageSide) * render::kMaxImageSide;
  decoder->flags |= AV_CODEC_FLAG_OUTPUT_CORRUPT;  // output, flagged, so that we can stop at them
  decoder->pkt_timebase = st->time_base;
  r = avcodec_open2(decoder.get(), codec, nullptr);
  if (r < 0) invalid(path, cat({"cannot open the ", codec->name, " decoder: ", av_error(r)}));
  frame.reset(av_frame_alloc());
  packet.reset(av_packet_alloc());
  if (!frame || !packet) throw std::bad_alloc();
  time_base = st->time_base;

  info.width = par->width;
  info.height = par->height;
  AVRational rate = st->avg_frame_rate;
  if (rate.num <= 0 || rate.den <= 0) rate = st->r_frame_rate;
  info.fps = rate.num > 0 && rate.den > 0 ? av_q2d(rate) : 0;
  if (!(info.fps > 0 && info.fps <= 1000)) info.fps = 30;
  info.frames = st->nb_frames > 0 ? st->nb_frames : -1;
  if (st->duration > 0 && st->duration != AV_NOPTS_VALUE) {
    info.duration = static_cast<double>(st->duration) * av_q2d(st->time_base);
  } else if (format->nb_streams == 1 && format->duration > 0 && format->duration != AV_NOPTS_VALUE) {
    info.duration = static_cast<double>(format->duration) / AV_TIME_BASE;
  }
  info.codec = avcodec_get_name(par->codec_id);
  info.container = format->iformat->name ? format->iformat->name : "";
}

bool VideoReader::Impl::convert(Frame& out, std::string& error) {
  const AVFrame* f = frame.get();
  if (f->width != info.width || f->height != info.height) {
    if (next_index == 0 && info.width == 0) {  // the container did not say: the first frame does
      info.width = f->width;
      info.height = f->height;
    } else {
      error = cat({"frame ", std::to_string(next_index), " is ", std::to_string(f->width), " x ",
                   std::to_string(f->height), ", not ", std::to_string(info.width), " x ", std::to_string(info.height)});
      return false;
    }
  }
  if (f->width <= 0 || f->height <= 0 || f->width > render::kMaxImageSide || f->height > render::kMaxImageSide) {
    error = cat({"frame ", std::to_string(next_index), " has a size out of range: ", std::to_string(f->width), " x ",
                 std::to_string(f->height)});
    return false;
  }
  const auto fmt = static_cast<AVPixelFormat>(f->format);
  const int space = sws_colorspace(f->colorspace);
  const int range = is_jpeg_range(fmt) || f->color_range == AVCOL_RANGE_JPEG ? 1 : 0;
  if (!sws || sws_w != f->width || sws_h != f->height || sws_format != f->format || sws_space != space || sws_range != range) {
    sws.reset(sws_getContext(f->width, f->height, fmt, f->width, f->height, AV_PIX_FMT_RGBA, kSwsFlags, nullptr, nullptr,
                             nullptr));
    if (!sws) {
      const char* name = av_get_pix_fmt_name(fmt);
      error = cat({"cannot convert the pixel format ", name ? name : "(unknown)", " to RGBA"});
      return false;
    }
    // The source's matrix and range; RGBA full range. (A no-op for RGB sources.)
    sws_setColorspaceDetails(sws.get(), sws_getCoefficients(space), range, sws_getCoefficients(SWS_CS_ITU601), 1, 0,
                             1 << 16, 1 << 16);
    sws_w = f->width, sws_h = f->height, sws_format = f->format, sws_space = space, sws_range = range;
  }
  out.image.width = f->width;
  out.image.height = f->height;
  out.image.rgba.resize(4 * static_cast<std::size_t>(f->width) * static_cast<std::size_t>(f->height));
  std::uint8_t* dst[4] = {out.image.rgba.data(), nullptr, nullptr, nullptr};
  int dst_stride[4] = {4 * f->width, 0, 0, 0};
  const int rows = sws_scale(sws.get(), f->data, f->linesize, 0, f->height, dst, dst_stride);
  if (rows != f->height) {
    error = cat({"frame ", std::to_string(next_index), ": pixel conversion failed"});
    return false;
  }
  // Formats without alpha come out opaque; a frame with alpha keeps it (video frames have none).
  std::int64_t pts = f->best_effort_timestamp;
  if (pts == AV_NOPTS_VALUE) pts = f->pts;
  if (pts != AV_NOPTS_VALUE && first_pts == AV_NOPTS_VALUE) first_pts = pts;
  double t = pts != AV_NOPTS_VALUE ? static_cast<double>(pts - first_pts) * av_q2d(time_base)
                                   : static_cast<double>(next_index) / info.fps;
  if (!std::isfinite(t)) t = static_cast<double>(next_index) / info.fps;
  out.time = t;
  out.index = next_index++;
  last_time = t;
  return true;
}

bool VideoReader::Impl::next_file_frame(Frame& out, std::string& error) {
  for (;;) {
    int r = avcodec_receive_frame(decoder.get(), frame.get());
    if (r == 0) {
      if ((frame->flags & AV_FRAME_FLAG_CORRUPT) != 0 || frame->decode_error_flags != 0) {
        av_frame_unref(frame.get());
        // Before the first good frame (a stream cut in the middle of a group of pictures
        // starts with frames that refer to missing ones): skipped, up to a bound.
        if (next_index == 0 && pending.empty() && ++skipped_leading <= kMaxLeadingCorrupt) continue;
        error = pending.empty() ? std::string("a corrupt frame") : pending;
        return false;
      }
      const bool ok = convert(out, error);
      av_frame_unref(frame.get());
      return ok;
    }
    if (r == AVERROR_EOF) {
      error = pending;
      return false;
    }
    if (r != AVERROR(EAGAIN)) {
      error = pending.empty() ? cat({"decoding failed: ", av_error(r)}) : pending;
      return false;
    }
    if (flushing) {  // a decoder that wants input while draining: nothing more comes
      error = pending;
      return false;
    }
    r = av_read_frame(format.get(), packet.get());
    if (r < 0) {
      if (r != AVERROR_EOF) pending = cat({"reading failed: ", av_error(r)});
      flushing = true;
      avcodec_send_packet(decoder.get(), nullptr);
      continue;
    }
    if (packet->stream_index != stream) {
      av_packet_unref(packet.get());
      continue;
    }
    if ((packet->flags & AV_PKT_FLAG_CORRUPT) != 0) {
      av_packet_unref(packet.get());
      pending = "a corrupt or incomplete packet";
      flushing = true;
      avcodec_send_packet(decoder.get(), nullptr);
      continue;
    }
    if (packet->pos >= 0) last_packet_end = std::max(last_packet_end, packet->pos + packet->size);
    r = avcodec_send_packet(decoder.get(), packet.get());
    av_packet_unref(packet.get());
    if (r < 0 && r != AVERROR(EAGAIN)) {
      pending = cat({"decoding failed: ", av_error(r)});
      flushing = true;
      avcodec_send_packet(decoder.get(), nullptr);
    }
  }
}

// At a clean end: is anything missing that the container promised?
void VideoReader::Impl::end_check() {
  if (folder || !warning.empty()) return;
  if (info.frames > 0 && next_index + skipped_leading < info.frames) {
    warning = cat({"the container says ", std::to_string(info.frames), " frames, ", std::to_string(next_index),
                   " decoded"});
  } else if (info.duration > 0 && info.frames <= 0 && last_time >= 0 && last_time + 1.5 / info.fps < info.duration) {
    std::array<char, 96> b{};
    std::snprintf(b.data(), b.size(), "the container says %.3f s, the last frame is at %.3f s", info.duration, last_time);
    warning = b.data();
  } else if (std::string_view(info.container) == "yuv4mpegpipe" && format->pb != nullptr && last_packet_end >= 0) {
    const std::int64_t size = avio_size(format->pb);
    if (size > last_packet_end)
      warning = cat({std::to_string(size - last_packet_end), " bytes after the last complete frame"});
  }
}

VideoReader::VideoReader(const std::filesystem::path& path, const ReaderOptions& options) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  if (!(std::isfinite(options.folder_fps) && options.folder_fps > 0 && options.folder_fps <= 1000))
    invalid(path, cat({"folder_fps ", std::to_string(options.folder_fps), " is out of range (0, 1000]"}));
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st))
    io_error(path, ec && ec != std::errc::no_such_file_or_directory ? cat({"cannot read: ", ec.message()})
                                                                     : std::string("no such file or directory"));
  if (std::filesystem::is_directory(st)) {
    impl_->open_folder(options);
  } else {
    impl_->open_file();
  }
  Frame first;
  std::string error;
  if (!impl_->next(first, error)) {
    invalid(path, error.empty() ? std::string("no frame decodes: the video is empty")
                                : cat({"truncated or corrupt before its first frame: ", error}));
  }
  impl_->prefetched = std::move(first);
}

VideoReader::~VideoReader() = default;
VideoReader::VideoReader(VideoReader&&) noexcept = default;
VideoReader& VideoReader::operator=(VideoReader&&) noexcept = default;

const VideoInfo& VideoReader::info() const { return impl_->info; }
const std::string& VideoReader::warning() const { return impl_->warning; }

bool VideoReader::read(Frame& frame) {
  Impl& m = *impl_;
  if (m.prefetched) {
    frame = std::move(*m.prefetched);
    m.prefetched.reset();
    return true;
  }
  if (m.ended) return false;
  std::string error;
  if (m.next(frame, error)) return true;
  m.ended = true;
  if (!error.empty()) {
    m.warning = cat({m.path.string(), ": truncated or corrupt after frame ", std::to_string(m.next_index - 1), ": ", error});
  } else {
    m.end_check();
    if (!m.warning.empty())
      m.warning = cat({m.path.string(), ": truncated or corrupt after frame ", std::to_string(m.next_index - 1), ": ",
                       m.warning});
  }
  // The decoder's buffers go now: a reader kept after its end holds no frames.
  m.decoder.reset();
  m.sws.reset();
  m.format.reset();
  return false;
}

// ---- the writer -----------------------------------------------------------------------------------

struct VideoWriter::Impl {
  std::filesystem::path path, tmp;
  int width = 0, height = 0;
  std::unique_ptr<AVFormatContext, void (*)(AVFormatContext*)> format{nullptr, [](AVFormatContext* f) {
                                                                         if (f == nullptr) return;
                                                                         if (f->pb != nullptr) avio_closep(&f->pb);
                                                                         avformat_free_context(f);
                                                                       }};
  std::unique_ptr<AVCodecContext, CodecCloser> encoder;
  std::unique_ptr<AVFrame, FrameCloser> frame;
  std::unique_ptr<AVPacket, PacketCloser> packet;
  std::unique_ptr<SwsContext, SwsCloser> sws;
  AVStream* stream = nullptr;
  std::int64_t frames = 0;
  bool closed = false, failed = false, header_written = false;

  ~Impl() { discard(); }
  void discard() {
    format.reset();
    if (!tmp.empty() && !closed) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
    }
  }
  // Sends `f` (nullptr: flush) and writes every packet the encoder has. \throws IOError.
  void encode(AVFrame* f);
  [[noreturn]] void fail(std::string_view what) {
    failed = true;
    throw IOError(cat({"cannot write '", path.string(), "': ", what}));
  }
};

void VideoWriter::Impl::encode(AVFrame* f) {
  int r = avcodec_send_frame(encoder.get(), f);
  if (r < 0) fail(cat({"encoding failed: ", av_error(r)}));
  for (;;) {
    r = avcodec_receive_packet(encoder.get(), packet.get());
    if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return;
    if (r < 0) fail(cat({"encoding failed: ", av_error(r)}));
    av_packet_rescale_ts(packet.get(), encoder->time_base, stream->time_base);
    packet->stream_index = stream->index;
    r = av_interleaved_write_frame(format.get(), packet.get());  // takes the packet's reference
    if (r < 0) fail(av_error(r));
  }
}

VideoWriter::VideoWriter(const std::filesystem::path& path, int width, int height, const WriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  init_ffmpeg();
  Impl& m = *impl_;
  m.path = path;
  m.width = width;
  m.height = height;
  if (width < 1 || height < 1 || width > render::kMaxImageSide || height > render::kMaxImageSide)
    invalid(path, cat({"the size ", std::to_string(width), " x ", std::to_string(height), " is out of range 1 .. ",
                       std::to_string(render::kMaxImageSide)}));
  if (!(std::isfinite(options.fps) && options.fps > 0 && options.fps <= 1000))
    invalid(path, cat({"fps ", std::to_string(options.fps), " is out of range (0, 1000]"}));
  if (options.crf < 0 || options.crf > 51)
    invalid(path, cat({"crf ", std::to_string(options.crf), " is out of range 0 .. 51"}));

  const std::string ext = lower(path.extension().string());
  const char* muxer = nullptr;
  std::vector<std::string> codecs;
  if (ext == ".mp4" || ext == ".m4v") muxer = "mp4", codecs = {"libx264", "mpeg4"};
  else if (ext == ".mov") muxer = "mov", codecs = {"libx264", "mpeg4"};
  else if (ext == ".mkv") muxer = "matroska", codecs = {"libx264", "mpeg4"};
  else if (ext == ".webm") muxer = "webm", codecs = {"libvpx-vp9", "libvpx"};
  else if (ext == ".avi") muxer = "avi", codecs = {"mjpeg"};
  else if (ext == ".y4m") muxer = "yuv4mpegpipe", codecs = {"wrapped_avframe"};
  else
    invalid(path, cat({"unknown video extension '", ext, "': use .mp4, .webm, .avi, .y4m (or .mov, .mkv, .m4v)"}));
  if (!options.codec.empty()) codecs = {options.codec == "rawvideo" && ext == ".y4m" ? "wrapped_avframe" : options.codec};
  const AVCodec* codec = nullptr;
  for (const std::string& c : codecs)
    if ((codec = avcodec_find_encoder_by_name(c.c_str())) != nullptr) break;
  if (codec == nullptr) {
    std::string list;
    for (const std::string& c : codecs) list.append(list.empty() ? "" : ", ").append(c);
    invalid(path, cat({"no encoder ", list, " in this FFmpeg"}));
  }
  if (codec->type != AVMEDIA_TYPE_VIDEO) invalid(path, cat({"encoder ", codec->name, " is not a video encoder"}));

  // The pixel format: 4:4:4 for MJPEG and Y4M; yuv420p when the encoder has it.
  AVPixelFormat pix = AV_PIX_FMT_NONE;
  const std::string_view cname(codec->name);
  const auto supports = [&](AVPixelFormat f) {
    if (codec->pix_fmts == nullptr) return true;
    for (const AVPixelFormat* p = codec->pix_fmts; *p != AV_PIX_FMT_NONE; ++p)
      if (*p == f) return true;
    return false;
  };
  if (cname == "mjpeg" && supports(AV_PIX_FMT_YUVJ444P)) pix = AV_PIX_FMT_YUVJ444P;
  else if (cname == "wrapped_avframe" || cname == "rawvideo") pix = AV_PIX_FMT_YUV444P;
  else if (supports(AV_PIX_FMT_YUV420P)) pix = AV_PIX_FMT_YUV420P;
  else if (codec->pix_fmts != nullptr) pix = codec->pix_fmts[0];
  else pix = AV_PIX_FMT_YUV420P;
  if (!options.pixel_format.empty()) {
    pix = av_get_pix_fmt(options.pixel_format.c_str());
    if (pix == AV_PIX_FMT_NONE) invalid(path, cat({"unknown pixel format '", options.pixel_format, "'"}));
    if (!supports(pix)) invalid(path, cat({"encoder ", codec->name, " does not take pixel format ", options.pixel_format}));
  }
  const AVPixFmtDescriptor* desc = av_pix_fmt_desc_get(pix);
  if (desc == nullptr) invalid(path, cat({"encoder ", codec->name, " has no usable pixel format"}));
  const int sub_w = 1 << desc->log2_chroma_w, sub_h = 1 << desc->log2_chroma_h;
  if (width % sub_w != 0 || height % sub_h != 0)
    invalid(path, cat({"the size ", std::to_string(width), " x ", std::to_string(height), " must be even for ", codec->name,
                       " (", av_get_pix_fmt_name(pix), "): choose an even width and height, or .avi / .y4m"}));

  m.tmp = io::temporary_path(path);
  AVFormatContext* raw = nullptr;
  int r = avformat_alloc_output_context2(&raw, nullptr, muxer, m.tmp.c_str());
  if (r < 0 || raw == nullptr) invalid(path, cat({"cannot set up the ", muxer, " muxer: ", av_error(r)}));
  m.format.reset(raw);
  m.stream = avformat_new_stream(m.format.get(), nullptr);
  m.encoder.reset(avcodec_alloc_context3(codec));
  m.frame.reset(av_frame_alloc());
  m.packet.reset(av_packet_alloc());
  if (m.stream == nullptr || !m.encoder || !m.frame || !m.packet) throw std::bad_alloc();
  AVCodecContext* e = m.encoder.get();
  const AVRational rate = av_d2q(options.fps, 65535);
  e->width = width;
  e->height = height;
  e->pix_fmt = pix;
  e->time_base = av_inv_q(rate);
  e->framerate = rate;
  e->sample_aspect_ratio = AVRational{1, 1};
  e->colorspace = AVCOL_SPC_SMPTE170M;
  e->color_range = is_jpeg_range(pix) ? AVCOL_RANGE_JPEG : AVCOL_RANGE_MPEG;
  e->thread_count = 1;
  if ((m.format->oformat->flags & AVFMT_GLOBALHEADER) != 0) e->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  AVDictionary* copts = nullptr;
  const std::string crf = std::to_string(options.crf);
  if (cname == "libx264" || cname == "libx264rgb") {
    av_dict_set(&copts, "crf", crf.c_str(), 0);
    av_dict_set(&copts, "preset", "fast", 0);
  } else if (cname == "libvpx-vp9") {
    av_dict_set(&copts, "crf", crf.c_str(), 0);
    av_dict_set(&copts, "b", "0", 0);
    av_dict_set(&copts, "deadline", "good", 0);
    av_dict_set(&copts, "cpu-used", "4", 0);
  } else if (cname == "libvpx") {
    av_dict_set(&copts, "crf", std::to_string(std::max(options.crf, 4)).c_str(), 0);
    av_dict_set(&copts, "b", "4M", 0);
    av_dict_set(&copts, "deadline", "good", 0);
    av_dict_set(&copts, "cpu-used", "4", 0);
  } else if (cname == "mpeg4" || cname == "mjpeg") {
    e->flags |= AV_CODEC_FLAG_QSCALE;
    e->global_quality = FF_QP2LAMBDA * std::clamp(options.crf / 6, 2, 31);
    if (cname == "mjpeg") {
      e->qmin = 1;
      e->qmax = 31;
    }
  }
  r = avcodec_open2(e, codec, &copts);
  av_dict_free(&copts);
  if (r < 0) invalid(path, cat({"cannot open the ", codec->name, " encoder at ", std::to_string(width), " x ",
                                std::to_string(height), ": ", av_error(r)}));
  r = avcodec_parameters_from_context(m.stream->codecpar, e);
  if (r < 0) invalid(path, cat({"cannot set up the stream: ", av_error(r)}));
  m.stream->time_base = e->time_base;
  m.stream->avg_frame_rate = rate;
  m.stream->r_frame_rate = rate;

  m.frame->format = pix;
  m.frame->width = width;
  m.frame->height = height;
  m.frame->colorspace = e->colorspace;
  m.frame->color_range = e->color_range;
  r = av_frame_get_buffer(m.frame.get(), 0);
  if (r < 0) throw std::bad_alloc();
  m.sws.reset(sws_getContext(width, height, AV_PIX_FMT_RGBA, width, height, pix, kSwsFlags, nullptr, nullptr, nullptr));
  if (!m.sws) invalid(path, cat({"cannot convert RGBA to ", av_get_pix_fmt_name(pix)}));
  sws_setColorspaceDetails(m.sws.get(), sws_getCoefficients(SWS_CS_ITU601), 1, sws_getCoefficients(SWS_CS_ITU601),
                           is_jpeg_range(pix) ? 1 : 0, 0, 1 << 16, 1 << 16);

  const std::string url = cat({"file:", m.tmp.string()});
  r = avio_open2(&m.format->pb, url.c_str(), AVIO_FLAG_WRITE, nullptr, nullptr);
  if (r < 0) io_error(path, cat({"cannot create '", m.tmp.string(), "': ", av_error(r)}));
  AVDictionary* mopts = nullptr;
  if (std::string_view(muxer) == "mp4" || std::string_view(muxer) == "mov") av_dict_set(&mopts, "movflags", "+faststart", 0);
  r = avformat_write_header(m.format.get(), &mopts);
  av_dict_free(&mopts);
  if (r < 0) {
    const std::string why = av_error(r);
    m.discard();
    io_error(path, cat({"cannot write the header: ", why}));
  }
  m.header_written = true;
}

VideoWriter::~VideoWriter() = default;
VideoWriter::VideoWriter(VideoWriter&&) noexcept = default;
VideoWriter& VideoWriter::operator=(VideoWriter&&) noexcept = default;

std::int64_t VideoWriter::frames() const { return impl_ ? impl_->frames : 0; }

void VideoWriter::write(const render::Image& image) {
  if (!impl_ || impl_->closed) throw std::logic_error("adm::video::VideoWriter::write after close");
  Impl& m = *impl_;
  if (m.failed) throw IOError(cat({"cannot write '", m.path.string(), "': an earlier write failed"}));
  if (image.width != m.width || image.height != m.height)
    invalid(m.path, cat({"frame ", std::to_string(m.frames), " is ", std::to_string(image.width), " x ",
                         std::to_string(image.height), ", the video ", std::to_string(m.width), " x ",
                         std::to_string(m.height)}));
  render::validate(image, "video frame");
  init_ffmpeg();
  if (av_frame_make_writable(m.frame.get()) < 0) throw std::bad_alloc();  // the encoder may hold the last one
  const std::uint8_t* src[4] = {image.rgba.data(), nullptr, nullptr, nullptr};
  const int src_stride[4] = {4 * image.width, 0, 0, 0};
  sws_scale(m.sws.get(), src, src_stride, 0, image.height, m.frame->data, m.frame->linesize);
  m.frame->pts = m.frames;
  m.encode(m.frame.get());
  ++m.frames;
}

void VideoWriter::close() {
  if (!impl_ || impl_->closed) throw std::logic_error("adm::video::VideoWriter::close called twice");
  Impl& m = *impl_;
  if (m.failed) {
    m.discard();
    throw IOError(cat({"cannot write '", m.path.string(), "': an earlier write failed"}));
  }
  init_ffmpeg();
  try {
    m.encode(nullptr);
    int r = av_write_trailer(m.format.get());
    if (r < 0) m.fail(cat({"cannot write the trailer: ", av_error(r)}));
    r = m.format->pb->error;
    if (r < 0) m.fail(av_error(r));
    r = avio_closep(&m.format->pb);
    if (r < 0) m.fail(av_error(r));
  } catch (...) {
    m.discard();
    throw;
  }
  m.format.reset();
  m.encoder.reset();
  m.failed = true;                      // until the file is in place
  io::commit_temporary(m.tmp, m.path);  // removes the temporary itself if it fails
  m.failed = false;
  m.closed = true;
}

}  // namespace adm::video
