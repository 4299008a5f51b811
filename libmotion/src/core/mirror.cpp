#include "motion/core/mirror.h"

#include <fmt/format.h>

#include <cctype>
#include <unordered_map>

#include "motion/core/error.h"

namespace motion {

namespace {

template <typename T>
Array<T> mirror_joints_impl(const Array<T>& joints, const Skeleton& skel) {
  const int J = skel.n_joints;
  if (joints.ndim() != 3 || joints.dim(1) != J || joints.dim(2) != 3)
    throw Error(fmt::format("mirror_joints: expected joints [T, {}, 3] ({} skeleton), got {}", J,
                            skel.name, shape_str(joints.shape)));
  const std::vector<int> perm = skel.mirror_permutation();
  Array<T> out(joints.shape);
  const int64_t T_ = joints.dim(0);
  for (int64_t t = 0; t < T_; ++t) {
    const T* in = joints.ptr() + t * J * 3;
    T* o = out.ptr() + t * J * 3;
    for (int j = 0; j < J; ++j) {
      const T* s = in + 3 * perm[j];
      o[3 * j] = -s[0];
      o[3 * j + 1] = s[1];
      o[3 * j + 2] = s[2];
    }
  }
  return out;
}

bool is_alpha(char c) { return std::isalpha(static_cast<unsigned char>(c)) != 0; }

std::string lower(const std::string& s) {
  std::string r = s;
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

// The replacement written in the case pattern of the original word: "LEFT" -> "RIGHT",
// "Left" -> "Right", "left" -> "right".
std::string match_case(const std::string& repl, const std::string& orig) {
  bool all_upper = orig.size() > 1, first_upper = std::isupper(static_cast<unsigned char>(orig[0]));
  for (char c : orig)
    if (is_alpha(c) && !std::isupper(static_cast<unsigned char>(c))) all_upper = false;
  std::string r = repl;
  if (all_upper) {
    for (char& c : r) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  } else if (first_upper) {
    r[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(r[0])));
  }
  return r;
}

const std::unordered_map<std::string, std::string>& swaps() {
  static const std::unordered_map<std::string, std::string> m = [] {
    std::unordered_map<std::string, std::string> m;
    const auto pair = [&](const char* a, const char* b) {
      m[a] = b;
      m[b] = a;
    };
    pair("left", "right");
    pair("leftward", "rightward");
    pair("leftwards", "rightwards");
    pair("leftmost", "rightmost");
    pair("lefthand", "righthand");
    pair("lefthanded", "righthanded");
    pair("leftside", "rightside");
    pair("clockwise", "counterclockwise");
    m["anticlockwise"] = "clockwise";
    m["counterclockwise"] = "clockwise";
    return m;
  }();
  return m;
}

// End of the alphabetic word starting at i.
size_t word_end(const std::string& s, size_t i) {
  while (i < s.size() && is_alpha(s[i])) ++i;
  return i;
}

// The next word after position j (the end of a word), skipping a "/POS" token suffix and one
// space. Returns "" when there is none.
std::string next_word(const std::string& s, size_t j, size_t* end = nullptr) {
  if (j < s.size() && s[j] == '/') j = word_end(s, j + 1);
  if (j >= s.size() || s[j] != ' ') return "";
  const size_t k = word_end(s, j + 1);
  if (end) *end = k;
  return lower(s.substr(j + 1, k - j - 1));
}

}  // namespace

FloatArray mirror_smplh_joints(const FloatArray& joints) {
  if (joints.ndim() != 3 || (joints.dim(1) != 22 && joints.dim(1) != 52) || joints.dim(2) != 3)
    throw Error(fmt::format("mirror_smplh_joints: expected joints [T, 22, 3] or [T, 52, 3], got {}",
                            shape_str(joints.shape)));
  const int J = static_cast<int>(joints.dim(1));
  static const int right[] = {2,  5,  8,  11, 14, 17, 19, 21, 43, 44, 45, 46,
                              47, 48, 40, 41, 42, 37, 38, 39, 49, 50, 51};
  static const int left[] = {1,  4,  7,  10, 13, 16, 18, 20, 22, 23, 24, 34,
                             35, 36, 25, 26, 27, 31, 32, 33, 28, 29, 30};
  std::vector<int> perm(J);
  for (int j = 0; j < J; ++j) perm[j] = j;
  const int n_pairs = J == 52 ? 23 : 8;
  for (int k = 0; k < n_pairs; ++k) perm[right[k]] = left[k], perm[left[k]] = right[k];
  FloatArray out(joints.shape);
  for (int64_t t = 0; t < joints.dim(0); ++t)
    for (int j = 0; j < J; ++j) {
      const float* s = joints.ptr() + (t * J + perm[j]) * 3;
      float* o = out.ptr() + (t * J + j) * 3;
      o[0] = -s[0], o[1] = s[1], o[2] = s[2];
    }
  return out;
}

FloatArray mirror_joints(const FloatArray& joints, const Skeleton& skel) {
  return mirror_joints_impl(joints, skel);
}
DoubleArray mirror_joints(const DoubleArray& joints, const Skeleton& skel) {
  return mirror_joints_impl(joints, skel);
}

namespace {

template <typename T>
Array<T> mirror_features_impl(const Array<T>& feats, const Skeleton& skel) {
  const int J = skel.n_joints;
  const int D = skel.feature_dim();
  if (feats.ndim() < 2 || feats.shape.back() != D)
    throw Error(fmt::format("mirror_features: expected features [N, {}] ({} skeleton), got {}", D,
                            skel.name, shape_str(feats.shape)));
  const std::vector<int> perm = skel.mirror_permutation();
  const int rot0 = 4 + 3 * (J - 1), vel0 = 4 + 9 * (J - 1), foot0 = D - 4;
  // M R M on the two stored columns of a rotation: (+, -, -, -, +, +).
  const T rot_sign[6] = {1, -1, -1, -1, 1, 1};
  Array<T> out(feats.shape);
  const int64_t rows = feats.numel() / D;
  for (int64_t r = 0; r < rows; ++r) {
    const T* in = feats.ptr() + r * D;
    T* o = out.ptr() + r * D;
    o[0] = -in[0];
    o[1] = -in[1];
    o[2] = in[2];
    o[3] = in[3];
    for (int j = 1; j < J; ++j) {
      const int s = perm[j];
      const T* ric = in + 4 + 3 * (s - 1);
      o[4 + 3 * (j - 1)] = -ric[0];
      o[5 + 3 * (j - 1)] = ric[1];
      o[6 + 3 * (j - 1)] = ric[2];
      const T* rot = in + rot0 + 6 * (s - 1);
      for (int k = 0; k < 6; ++k) o[rot0 + 6 * (j - 1) + k] = rot_sign[k] * rot[k];
    }
    for (int j = 0; j < J; ++j) {
      const T* v = in + vel0 + 3 * perm[j];
      o[vel0 + 3 * j] = -v[0];
      o[vel0 + 3 * j + 1] = v[1];
      o[vel0 + 3 * j + 2] = v[2];
    }
    o[foot0] = in[foot0 + 2];
    o[foot0 + 1] = in[foot0 + 3];
    o[foot0 + 2] = in[foot0];
    o[foot0 + 3] = in[foot0 + 1];
  }
  return out;
}

}  // namespace

FloatArray mirror_features(const FloatArray& feats, const Skeleton& skel) {
  return mirror_features_impl(feats, skel);
}
DoubleArray mirror_features(const DoubleArray& feats, const Skeleton& skel) {
  return mirror_features_impl(feats, skel);
}

std::string mirror_caption(const std::string& text) {
  const auto& m = swaps();
  std::string out;
  out.reserve(text.size() + 8);
  std::string prev;  // previous word, lower case
  size_t i = 0;
  while (i < text.size()) {
    if (!is_alpha(text[i])) {
      out.push_back(text[i++]);
      continue;
    }
    const size_t j = word_end(text, i);
    const std::string w = text.substr(i, j - i);
    const std::string lw = lower(w);
    // "counter-clockwise", "anti-clockwise", "counter clockwise" -> "clockwise".
    if ((lw == "counter" || lw == "anti") && j < text.size() &&
        (text[j] == '-' || text[j] == ' ')) {
      const size_t k = word_end(text, j + 1);
      if (lower(text.substr(j + 1, k - j - 1)) == "clockwise") {
        out += match_case("clockwise", w);
        prev = "clockwise";
        i = k;
        continue;
      }
    }
    bool keep = false;
    if (lw == "right") {
      // "right away", "right now" and "all right" are not directions.
      const std::string nw = next_word(text, j);
      keep = nw == "away" || nw == "now" || prev == "all";
    }
    const auto it = keep ? m.end() : m.find(lw);
    out += it == m.end() ? w : match_case(it->second, w);
    prev = lw;
    i = j;
  }
  return out;
}

}  // namespace motion
