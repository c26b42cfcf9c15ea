// adm-bench's entry point. One allocator policy for every library measured: glibc would
// otherwise return the heap to the kernel whenever a large mesh is freed and make the next
// iteration page-fault through fresh memory, a cost that lands on whichever library happens
// to cross glibc's thresholds (OpenMesh did: 4-5x slower splits) rather than on its code.
#include <benchmark/benchmark.h>
#include <malloc.h>

int main(int argc, char** argv) {
  mallopt(M_MMAP_MAX, 0);               // serve large blocks from the heap, not fresh mmaps
  mallopt(M_TRIM_THRESHOLD, 1 << 30);   // and keep freed heap memory for reuse
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
