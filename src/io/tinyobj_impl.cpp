// tinyobjloader (Debian libtinyobjloader-dev) compiled into adm_io in double precision:
// Debian's shared library is built with float coordinates, which would round every OBJ
// coordinate to 7 digits and break write/read round trips.
#define TINYOBJLOADER_IMPLEMENTATION
#include <tiny_obj_loader.h>
