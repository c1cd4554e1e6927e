# Benchmarks (Google Benchmark): performance targets live here, never in tests.
# Build with -DNAVCAL_BUILD_BENCH=ON (preset "bench"); run build/bench/bench/navcal_bench.
add_executable(navcal_bench)
target_link_libraries(navcal_bench PRIVATE navcal::core navcal::drivers benchmark::benchmark_main)
include(navigation_bench.cmake OPTIONAL)
include(analysis_bench.cmake OPTIONAL)
include(formats_bench.cmake OPTIONAL)
include(filter_bench.cmake OPTIONAL)
include(ingest_bench.cmake)
