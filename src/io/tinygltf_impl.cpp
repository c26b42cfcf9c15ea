// tinygltf (Debian libtinygltf-dev, header-only use) compiled into adm_io, configured in
// tinygltf.h. The only translation unit that defines TINYGLTF_IMPLEMENTATION. It defines
// no STB_IMAGE*_IMPLEMENTATION either: tinygltf.h turns stb off.
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf.h"
