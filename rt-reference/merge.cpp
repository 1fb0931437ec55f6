// rt-reference merge: combines --shard renders exactly, weighted by their sample counts.
#include "cli.h"
#include "error.h"
#include "film.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

const char* kUsage =
    "SHARD.exr... --out IMAGE.exr\n"
    "  Reads SHARD.exr.accum (the exact sample sums) beside each shard image; the shards must be\n"
    "  of one render and hold disjoint sample indices. All shards of a render give the image a\n"
    "  one-shot render would, bit for bit.";

int run_merge(Args& args) {
  const fs::path out = args.require("--out");
  args.finish();
  if (args.positional().empty()) throw Error("merge", "expected shard images (see --help)");
  if (out.extension() != ".exr") throw Error(out.string(), "the output must be an .exr file");
  require_writable_parent(out);
  std::vector<Film> films;
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& p : args.positional()) {
    fs::path shard = p;
    if (fs::equivalent(shard, out, ec)) throw Error(out.string(), "refusing to overwrite the input shard");
    fs::path state = shard.extension() == ".accum" ? shard : state_path(shard);
    if (!fs::exists(state, ec)) throw Error(state.string(), "no such file (a shard needs its .accum sums beside the image)");
    films.push_back(load_film(state));
    names.push_back(state.string());
  }
  write_image(out, film_image(merge_films(films, names)));
  return 0;
}

CommandRegistration reg{{"merge", "combine --shard renders into one image, exactly", kUsage, {}, run_merge}};

}  // namespace

}  // namespace envmap
