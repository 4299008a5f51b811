#include "motion/data/dataset.h"

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;
using Catch::Matchers::Contains;

TEST_CASE("caption lines parse as HumanML3D writes them", "[dataset]") {
  const auto c = parse_caption_line("a man kicks something with his left leg.#a/DET man/NOUN kick/VERB#0.0#0.0\n", "t");
  CHECK(c.text == "a man kicks something with his left leg.");
  CHECK(c.tokens == std::vector<std::string>{"a/DET", "man/NOUN", "kick/VERB"});
  CHECK(c.start == 0.0);
  CHECK(c.end == 0.0);
  const auto n = parse_caption_line("walks#walk/VERB#nan#nan", "t");
  CHECK(n.start == 0.0);
  CHECK(n.end == 0.0);
  const auto s = parse_caption_line("runs#run/VERB#1.5#4.25", "t");
  CHECK(s.start == 1.5);
  CHECK(s.end == 4.25);
  CHECK(format_caption_line(s) == "runs#run/VERB#1.5#4.25");
  CHECK(format_caption_line(c) == "a man kicks something with his left leg.#a/DET man/NOUN kick/VERB#0.0#0.0");
}

TEST_CASE("bad caption lines name the file and field", "[dataset]") {
  CHECK_THROWS_WITH(parse_caption_line("no hashes here", "'t.txt' line 3"),
                    "'t.txt' line 3: bad caption line: expected 'caption#tokens#start#end', got 1 "
                    "field(s) in 'no hashes here'");
  CHECK_THROWS_WITH(parse_caption_line("a#b#zero#0.0", "'t.txt' line 1"),
                    "'t.txt' line 1: bad caption line: start 'zero' is not a number");
  CHECK_THROWS_WITH(parse_caption_line("a#b#-1#0.0", "x"), Contains("start/end must be >= 0 seconds"));
}

TEST_CASE("dataset folder of the HumanML3D samples", "[dataset][data]") {
  const Dataset ds(bipo_test::data_path("humanml3d-samples"));
  CHECK(ds.fps() == 20.0);
  CHECK(ds.has_stats());
  std::vector<std::string> missing;
  CHECK(ds.split_ids("train", &missing) == std::vector<std::string>{"012314", "M010655"});
  CHECK(missing.size() == 23384 - 2);
  CHECK(ds.split_ids("test") == std::vector<std::string>{"011673"});
  CHECK(ds.split_ids("all") == std::vector<std::string>{"011673", "012314", "M010655"});
  CHECK(ds.split_ids("val").empty());
  CHECK(ds.features("012314").shape == Shape{170, 263});
  CHECK(ds.joints("011673").shape == Shape{199, 22, 3});
  CHECK(ds.captions("012314").empty());  // the samples carry no texts/
  CHECK_THROWS_WITH(ds.split_ids("dev"), Contains("unknown split 'dev' (expected train, val, test, train_val or all)"));
}

TEST_CASE("dataset folder without split files lists its feature files", "[dataset]") {
  const std::string root = bipo_test::temp_dir("dataset_small");
  std::filesystem::create_directories(root + "/new_joint_vecs");
  std::filesystem::create_directories(root + "/texts");
  write_npy(root + "/new_joint_vecs/b.npy", FloatArray({3, 251}));
  write_npy(root + "/new_joint_vecs/a.npy", FloatArray({2, 251}));
  { std::ofstream(root + "/texts/a.txt") << "a person waves.#a/DET person/NOUN wave/VERB#0.0#0.0\n\nturns left#turn/VERB left/ADV#1.0#2.0\n"; }
  { std::ofstream(root + "/texts/b.txt") << "broken line\n"; }
  const Dataset ds(root + "/");
  CHECK(ds.root() == root);
  CHECK(ds.fps() == 12.5);  // 251-dim features: KIT-ML
  CHECK(ds.split_ids("all") == std::vector<std::string>{"a", "b"});
  CHECK_THROWS_WITH(ds.split_ids("train"), Contains("split file 'train.txt' not found"));
  const auto caps = ds.captions("a");
  REQUIRE(caps.size() == 2);
  CHECK(caps[1].text == "turns left");
  CHECK(caps[1].end == 2.0);
  CHECK_THROWS_WITH(ds.captions("b"), Contains("/texts/b.txt' line 1: bad caption line"));
  CHECK(ds.captions("zzz").empty());
  CHECK_FALSE(ds.has_stats());
  CHECK_THROWS_WITH(Dataset(root + "/texts"), Contains("not a HumanML3D-layout dataset folder (no new_joint_vecs/)"));
  CHECK_THROWS_WITH(Dataset(root + "/nope"), Contains("no such dataset folder"));
}
