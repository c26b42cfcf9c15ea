// tinygltf as adm_io uses it (not installed). Every translation unit that includes
// tiny_gltf.h must include it through this header, so all see the same configuration.
//
// No stb_image / stb_image_write: adm embeds PNG files as they are and reads their bytes
// back without decoding them (read_gltf installs its own image "loader" that keeps the
// bytes), so neither the stb implementations nor their include directory are needed.
#pragma once

#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#include <tiny_gltf.h>
