#pragma once
// What `rt-reference bench` (bench.cpp) shares with its peer bench against Blender Cycles
// (bench_cycles.cpp, `bench --peer cycles`).
#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "image.h"
#include "integrator.h"

namespace envmap {

namespace bench {

double median(std::vector<double> v);
double load_average();  // 1-minute load average, -1 when unknown

struct ThroughputResult {
  Image full;               // the last round's 2-thread image at the bench spp
  double seconds_2t = 0;    // the fastest 2-thread render of the rounds
};
// `rounds` rounds of raw Embree, 1-thread, 2-thread and two independent 1-thread renders of the
// scene's image at `spp`, back to back; writes pt_to_embree_ratio, scaling_2t and the other
// throughput keys (bench --help) into j.
ThroughputResult measure_throughput(const RenderScene& rs, uint64_t spp, int rounds, nlohmann::json& j);

}  // namespace bench

// `bench --peer cycles`: the options' help, and the run (bench.cpp hands over when --peer is given).
extern const char* const kPeerBenchUsage;
int run_peer_bench(Args& args);

}  // namespace envmap
