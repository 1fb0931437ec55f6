// The rt-reference README's scale-out recipes on real engines (issue 17): GNU parallel running
// shards, and a one-node Slurm cluster running an sbatch array with a task killed and resumed;
// each merge must equal the one-shot render bit for bit. tests/shards_on_engines.sh does the work
// as a user would type it; these tests skip, with its reason, where the packages are absent.
#include "e2e_util.h"

namespace {

using e2e::quote;

void run_recipe(const std::string& engine) {
  E2E_REQUIRE("rt-reference", "render");
  E2E_REQUIRE("rt-reference", "merge");
  const e2e::fs::path dir = e2e::scratch();
  e2e::Result r = e2e::run(quote((e2e::kSource / "tests" / "shards_on_engines.sh").string()) + " " + engine + " " +
                               quote(e2e::kBin.string()) + " " + quote(e2e::kSource.string()) + " " + quote(dir.string()),
                           240);
  if (r.code == 77) GTEST_SKIP() << r.output;
  ASSERT_EQ(r.code, 0) << r.output << "(files in " << dir << ")";
  std::printf("%s", r.output.c_str());
  e2e::fs::remove_all(dir);
}

TEST(ShardsOnEngines, GnuParallelShardsMergeToTheOneShotImage) { run_recipe("parallel"); }

TEST(ShardsOnEngines, SlurmArrayWithARequeuedTaskMergesToTheOneShotImage) { run_recipe("slurm"); }

}  // namespace
