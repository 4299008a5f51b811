#include "bipo/edit.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "test_data.h"

using namespace bipo;

namespace {

BipoTransformer edit_model() {
  TransformerConfig c;
  c.embed_dim = 16;
  c.n_head = 2;
  c.num_layers = 3;
  c.block_size = 21;
  c.clip_dim = 8;
  torch::manual_seed(17);
  BipoTransformer m(c);
  torch::NoGradGuard ng;
  for (auto& p : m->named_parameters()) {
    if (p.key().find("pos_embed") != std::string::npos) continue;
    if (p.value().dim() >= 2)
      p.value().normal_(0.0, 1.0 / std::sqrt(static_cast<double>(p.value().size(-1))));
    else
      p.value().normal_(0.0, 0.1);
    if (p.key().find("tok_emb") != std::string::npos) p.value().normal_(0.0, 1.0);
  }
  m->eval();
  return m;
}

torch::Tensor random_codes(int64_t M, uint64_t seed) {
  auto g = at::detail::createCPUGenerator(seed);
  return torch::randint(0, kNumCodes, {kNumParts, M}, g, torch::kLong);
}

}  // namespace

TEST_CASE("paper task windows follow the BAMM protocol", "[edit]") {
  auto w = task_windows(EditTask::kInpaint, 49);
  REQUIRE(w.size() == 1);
  CHECK((w[0].begin == 12 && w[0].end == 37));
  w = task_windows(EditTask::kOutpaint, 49);
  REQUIRE(w.size() == 2);
  CHECK((w[0].begin == 0 && w[0].end == 12 && w[1].begin == 37 && w[1].end == 49));
  w = task_windows(EditTask::kPrefix, 49);
  CHECK((w[0].begin == 24 && w[0].end == 49));
  w = task_windows(EditTask::kSuffix, 49);
  CHECK((w[0].begin == 0 && w[0].end == 25));
  CHECK_THROWS_WITH(task_windows(EditTask::kPrefix, 1), Catch::Contains("at least 2 tokens"));
  CHECK(parse_edit_task("outpaint") == EditTask::kOutpaint);
  CHECK_THROWS_WITH(parse_edit_task("inpainting"), Catch::Contains("'inpainting'"));
}

TEST_CASE("frame windows map to covering token windows", "[edit]") {
  auto w = frames_to_tokens(40, 120, 196);
  CHECK((w.begin == 10 && w.end == 30));
  w = frames_to_tokens(41, 119, 196);
  CHECK((w.begin == 10 && w.end == 30));
  w = frames_to_tokens(190, 196, 196);
  CHECK((w.begin == 47 && w.end == 49));
  CHECK_THROWS_WITH(frames_to_tokens(100, 200, 196), Catch::Contains("100:200") && Catch::Contains("196 frames"));
  CHECK_THROWS_WITH(frames_to_tokens(5, 5, 196), Catch::Contains("empty"));
  const auto ws = parse_frame_windows("0:40,80:120");
  REQUIRE(ws.size() == 2);
  CHECK((ws[1].first == 80 && ws[1].second == 120));
  CHECK_THROWS_WITH(parse_frame_windows("10-20"), Catch::Contains("bad frame window '10-20'"));
  CHECK_THROWS_WITH(parse_frame_windows("10:2x"), Catch::Contains("'10:2x'"));
}

TEST_CASE("edit requests validate tokens windows and parts", "[edit]") {
  TransformerConfig cfg;
  EditRequest r;
  r.tokens = random_codes(10, 1);
  r.windows = {{2, 5}};
  CHECK_NOTHROW(r.validate(cfg));
  auto bad = r;
  bad.tokens = r.tokens.clone();
  bad.tokens[0][0] = kEndId;
  CHECK_THROWS_WITH(bad.validate(cfg), Catch::Contains("codes 0..511") && Catch::Contains("512"));
  bad = r;
  bad.windows = {{8, 12}};
  CHECK_THROWS_WITH(bad.validate(cfg), Catch::Contains("8:12") && Catch::Contains("10 tokens"));
  bad = r;
  bad.parts = {6};
  CHECK_THROWS_WITH(bad.validate(cfg), Catch::Contains("part index 6"));
  bad = r;
  bad.allow_length_change = true;
  CHECK_THROWS_WITH(bad.validate(cfg), Catch::Contains("prefix edit"));
  bad = r;
  bad.tokens = random_codes(51, 1);
  CHECK_THROWS_WITH(bad.validate(cfg), Catch::Contains("51 tokens"));
}

TEST_CASE("edits keep every token outside the edit bit-identical", "[edit]") {
  auto m = edit_model();
  torch::manual_seed(2);
  const auto clip = torch::randn({4, 8});
  std::vector<EditRequest> reqs(4);
  const int64_t Ms[4] = {20, 13, 20, 7};
  for (int i = 0; i < 4; ++i) reqs[i].tokens = random_codes(Ms[i], 10 + i);
  reqs[0].windows = task_windows(EditTask::kInpaint, 20);
  reqs[1].windows = task_windows(EditTask::kOutpaint, 13);
  reqs[2].windows = {{3, 6}, {10, 15}};
  reqs[2].parts = {part_index("L_Arm"), part_index("R_Arm")};
  reqs[3].windows = task_windows(EditTask::kSuffix, 7);
  SampleOptions o;
  o.seed = 4;
  const auto out = edit_tokens(m, clip, reqs, o);
  REQUIRE(out.size() == 4);
  int64_t changed = 0;
  for (int i = 0; i < 4; ++i) {
    INFO("request " << i);
    REQUIRE(out[i].sizes() == reqs[i].tokens.sizes());
    const auto regen = reqs[i].regenerate_mask();
    const auto keep = regen.logical_not();
    CHECK(torch::equal(out[i].masked_select(keep), reqs[i].tokens.masked_select(keep)));
    CHECK(out[i].lt(kNumCodes).all().item<bool>());  // no END / PAD / MASK inside the motion
    changed += out[i].ne(reqs[i].tokens).logical_and(regen).sum().item<int64_t>();
  }
  CHECK(changed > 20);  // the edit really regenerated something
  // Deterministic for a seed.
  const auto again = edit_tokens(m, clip, reqs, o);
  for (int i = 0; i < 4; ++i) CHECK(torch::equal(again[i], out[i]));
}

TEST_CASE("body-part edits are conditioned by the kept parts", "[edit]") {
  // The same arm edit over two motions that differ only in the legs: the coordination layers
  // carry the leg change into the regenerated arm tokens (greedy, so no sampling noise).
  auto m = edit_model();
  torch::manual_seed(3);
  const auto clip = torch::randn({1, 8}).repeat({2, 1});
  EditRequest a;
  a.tokens = random_codes(16, 21);
  a.windows = {{4, 12}};
  a.parts = {part_index("R_Arm"), part_index("L_Arm")};
  EditRequest b = a;
  b.tokens = a.tokens.clone();
  b.tokens[part_index("R_Leg")].copy_(random_codes(16, 22)[0]);
  SampleOptions o;
  o.greedy = true;
  const auto out = edit_tokens(m, clip, {a, b}, o);
  // The arms' predictions over the masked window depend on the legs.
  auto ids = torch::full({2, 6, 20}, kPadId, torch::kLong);
  ids[0].narrow(1, 0, 16).copy_(a.tokens.masked_fill(a.regenerate_mask(), kMaskId));
  ids[1].narrow(1, 0, 16).copy_(b.tokens.masked_fill(b.regenerate_mask(), kMaskId));
  ids.select(2, 16).fill_(kEndId);
  torch::NoGradGuard ng;
  const auto logits = m->forward_bi(ids, clip);
  const auto arm = logits[part_index("L_Arm")].narrow(1, 5, 8);  // positions 4..11 -> outputs 5..12
  CHECK((arm[0] - arm[1]).abs().max().item<double>() > 1e-3);  // float noise is ~1e-7
  // The legs of each output are the input's; the arms differ somewhere or agree by argmax.
  CHECK(torch::equal(out[1][part_index("R_Leg")], b.tokens[part_index("R_Leg")]));
  CHECK(torch::equal(out[0][part_index("R_Leg")], a.tokens[part_index("R_Leg")]));
}

TEST_CASE("prefix edit with length change keeps the prefix and ends at END", "[edit]") {
  auto m = edit_model();
  torch::manual_seed(4);
  const auto clip = torch::randn({1, 8});
  EditRequest r;
  r.tokens = random_codes(12, 31);
  r.windows = task_windows(EditTask::kPrefix, 12);
  r.allow_length_change = true;
  SampleOptions o;
  o.seed = 8;
  const auto out = edit_tokens(m, clip, {r}, o);
  REQUIRE(out[0].size(0) == 6);
  CHECK(out[0].size(1) >= 6);
  CHECK(out[0].size(1) <= 20);
  CHECK(torch::equal(out[0].narrow(1, 0, 6), r.tokens.narrow(1, 0, 6)));
  CHECK(out[0].lt(kNumCodes).all().item<bool>());
}
