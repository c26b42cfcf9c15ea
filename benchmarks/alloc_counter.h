// Live heap bytes of the benchmark process, counted by replacing the global operator
// new/delete (alloc_counter.cpp). std::vector in adm, OpenMesh and CGAL all allocate through
// it, so "bytes held by a mesh" is measured the same way for all three libraries.
#pragma once

#include <cstddef>

namespace adm::bench {

/// Bytes currently allocated through operator new and not yet freed.
std::size_t live_heap_bytes() noexcept;

}  // namespace adm::bench
