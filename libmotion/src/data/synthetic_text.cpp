// Captions of the synthetic generator: templates per family and a small POS lexicon that
// fills HumanML3D's "word/POS" token field (motion/synthetic.h).
//
// Mirroring works on words: the captions of mirror_spec(spec) are mirror_caption() of the
// captions of spec, because every template is chosen from the caption picks alone (never from
// the side) and sides only ever appear as the words left/right and clockwise/counterclockwise.
#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <sstream>

#include "motion/core/error.h"
#include "motion/data/synthetic.h"
#include "synthetic_internal.h"

namespace motion {
namespace synth {
namespace {

struct Subject {
  const char* noun;
  const char* pos;  // possessive
};
const Subject kSubjects[] = {{"a person", "their"}, {"a man", "his"},    {"someone", "their"},
                             {"the person", "their"}, {"a woman", "her"}, {"the man", "his"}};

const char* number_word(int n) {
  static const char* w[] = {"zero", "one", "two",   "three", "four", "five",  "six",
                            "seven", "eight", "nine", "ten", "eleven", "twelve"};
  return n >= 0 && n <= 12 ? w[n] : "many";
}
std::string times_word(int n) {
  if (n == 1) return "once";
  if (n == 2) return "twice";
  return std::string(number_word(n)) + " times";
}

// -1 slow, 0 normal, +1 fast, from the family's speed.
int pace_of(const ActionParams& a) {
  double lo = 0.9, hi = 1.2;
  switch (a.family) {
    case Family::kWalk: lo = 0.85, hi = 1.15; break;
    case Family::kJog: lo = 2.1, hi = 2.5; break;
    case Family::kWalkBackward: lo = 0.55, hi = 0.75; break;
    case Family::kSideStepLeft: case Family::kSideStepRight: lo = 0.24, hi = 0.31; break;
    case Family::kCircleClockwise: case Family::kCircleCounterclockwise: lo = 0.85, hi = 1.05; break;
    case Family::kStepOver: lo = 0.0, hi = 10.0; break;
    default: break;
  }
  return a.speed < lo ? -1 : (a.speed > hi ? 1 : 0);
}

const char* side_word(int sign) { return sign > 0 ? "left" : "right"; }

int family_side(Family f) {
  switch (f) {
    case Family::kSideStepLeft: case Family::kTurnLeft: case Family::kWaveLeft:
    case Family::kRaiseLeftArm: case Family::kKickLeft: case Family::kStandLeftLeg:
      return 1;
    case Family::kSideStepRight: case Family::kTurnRight: case Family::kWaveRight:
    case Family::kRaiseRightArm: case Family::kKickRight: case Family::kStandRightLeg:
      return -1;
    default:
      return 0;
  }
}

// Verb-phrase templates (third person singular) of an action.
std::vector<std::string> templates(const ActionParams& a) {
  switch (a.family) {
    case Family::kWalk:
      return {"walks forward{sp}", "{pre}walks straight ahead", "walks forward at a {pace} pace",
              "takes several steps forward{sp}", "is walking forward{sp}"};
    case Family::kJog:
      return {"jogs forward{sp}", "runs forward at a {pace} pace", "{pre}jogs straight ahead",
              "is jogging forward{sp}", "runs ahead{sp}"};
    case Family::kWalkBackward:
      return {"walks backward{sp}", "{pre}walks backwards", "takes several steps backward{sp}",
              "moves backwards at a {pace} pace", "steps back{sp}"};
    case Family::kSideStepLeft:
    case Family::kSideStepRight:
      return {"steps sideways to the {side}{sp}", "{pre}moves sideways to {pos} {side}",
              "shuffles sideways to the {side}", "takes several steps to the {side}{sp}",
              "sidesteps to the {side}"};
    case Family::kTurnLeft:
    case Family::kTurnRight:
      if (a.variant == 1)
        return {"turns around to the {side}", "turns all the way around to {pos} {side}",
                "makes a half turn to the {side}", "spins around to the {side}{sp}",
                "turns {side} and faces the other way"};
      return {"turns to the {side}", "turns {side}", "makes a {side} turn",
              "{pre}turns to {pos} {side}", "turns {side} in place"};
    case Family::kCircleClockwise:
    case Family::kCircleCounterclockwise:
      return {"walks in a {dir} circle", "walks {dir} in a circle{sp}",
              "walks around in a circle {dir}", "{pre}walks a circle in the {dir} direction",
              "circles around {dir}"};
    case Family::kStepOver:
      return {"walks forward and steps over an obstacle", "steps over something while walking",
              "walks and steps over an object", "walks forward stepping high over an obstacle",
              "walks ahead and steps over something on the ground"};
    case Family::kJump:
      if (a.variant == 1)
        return {"jumps forward {times}", "leaps forward {times}", "does {njumps} forward",
                "jumps ahead {times}", "hops forward {times} with both feet"};
      return {"jumps up {times}", "jumps in place {times}", "does {njumps} in place",
              "jumps up and down {times}", "hops up {times} with both feet"};
    case Family::kSquat:
      return {"squats down {times}", "does {nsquats}", "bends {pos} knees and squats {times}",
              "crouches down and stands back up {times}", "performs {nsquats}"};
    case Family::kJumpingJacks:
      return {"does jumping jacks", "does {n} jumping jacks", "performs {n} jumping jacks",
              "does jumping jacks in place", "jumps with {pos} arms and legs spreading out {times}"};
    case Family::kBow:
      return {"bows {times}", "bends forward at the waist {times}", "takes a bow{timesopt}",
              "bows down{sp}{timesopt}", "leans forward and bows{timesopt}"};
    case Family::kClap:
      if (a.variant == 1)
        return {"claps {pos} hands above {pos} head", "raises {pos} hands and claps over {pos} head",
                "claps {n} times above {pos} head", "claps {pos} hands together over {pos} head",
                "lifts {pos} arms up and claps {n} times"};
      return {"claps {pos} hands", "claps {n} times", "claps {pos} hands in front of {pos} chest",
              "claps {pos} hands together {n} times", "claps {pos} hands{sp}"};
    case Family::kStretch:
      if (a.variant == 1)
        return {"stretches {pos} arms up and leans to the {lead} and then to the {unlead}",
                "raises {pos} arms and bends to the {lead} and to the {unlead}",
                "leans from side to side with {pos} arms above {pos} head",
                "stretches to the {lead} then to the {unlead} with both arms up",
                "lifts both arms and stretches {pos} sides"};
      if (a.variant == 2)
        return {"stretches {pos} arms out to the sides", "holds {pos} arms out and stretches",
                "spreads {pos} arms wide", "stretches both arms out sideways",
                "extends {pos} arms out to the sides"};
      return {"stretches {pos} arms above {pos} head", "reaches up and stretches",
              "raises both arms over {pos} head and stretches", "stretches upward{sp}",
              "stretches {pos} arms up high"};
    case Family::kWaveLeft:
    case Family::kWaveRight:
      if (a.variant == 1)
        return {"waves {pos} {side} arm high above {pos} head", "waves with {pos} {side} hand",
                "raises {pos} {side} arm up high and waves", "waves the {side} hand over {pos} head",
                "lifts {pos} {side} arm and waves"};
      return {"waves with {pos} {side} hand", "waves {pos} {side} hand", "raises {pos} {side} hand and waves",
              "waves hello with {pos} {side} hand", "uses {pos} {side} hand to wave"};
    case Family::kRaiseLeftArm:
    case Family::kRaiseRightArm:
    case Family::kRaiseBothArms: {
      const std::string arm = a.family == Family::kRaiseBothArms ? "both arms" : "{pos} {side} arm";
      const std::string arm2 = a.family == Family::kRaiseBothArms ? "both of {pos} arms" : "the {side} arm";
      if (a.variant == 0)
        return {"raises " + arm + " forward{timesopt}", "lifts " + arm + " in front of {pos} body{timesopt}",
                "holds " + arm2 + " out in front{timesopt}", "raises " + arm2 + " to the front{timesopt}",
                "{pre}lifts " + arm + " forward{timesopt}"};
      if (a.variant == 1)
        return {"raises " + arm + " out to the side{timesopt}", "lifts " + arm + " sideways{timesopt}",
                "raises " + arm2 + " to shoulder height{timesopt}", "holds " + arm + " out to the side{timesopt}",
                "{pre}lifts " + arm2 + " up sideways{timesopt}"};
      return {"raises " + arm + " above {pos} head{timesopt}", "lifts " + arm + " up high{timesopt}",
              "raises " + arm2 + " over {pos} head{timesopt}", "reaches up with " + arm + "{timesopt}",
              "{pre}raises " + arm2 + " up{timesopt}"};
    }
    case Family::kKickLeft:
    case Family::kKickRight:
      return {"kicks with {pos} {side} leg{timesopt}", "kicks {pos} {side} leg forward {times}",
              "kicks forward with the {side} foot{timesopt}", "lifts {pos} {side} leg and kicks{timesopt}",
              "does a kick with {pos} {side} leg{timesopt}"};
    case Family::kStandLeftLeg:
    case Family::kStandRightLeg:
      return {"stands on {pos} {side} leg", "balances on {pos} {side} foot",
              "lifts {pos} {other} foot and balances on {pos} {side} leg",
              "stands on the {side} leg with the {other} foot off the ground",
              "raises {pos} {other} leg and stands on the {side} one"};
    case Family::kCombo:
      break;
  }
  throw Error("make_captions: no templates for the combo family");
}

void replace_all(std::string& s, const std::string& key, const std::string& value) {
  for (size_t p = s.find(key); p != std::string::npos; p = s.find(key, p + value.size()))
    s.replace(p, key.size(), value);
}

std::string fill(std::string t, const ActionParams& a, const Subject& subj) {
  const int pace = pace_of(a);
  const int side = family_side(a.family);
  replace_all(t, "{sp}", pace < 0 ? " slowly" : pace > 0 ? " quickly" : "");
  replace_all(t, "{pre}", pace < 0 ? "slowly " : pace > 0 ? "quickly " : "");
  replace_all(t, "{pace}", pace < 0 ? "slow" : pace > 0 ? "fast" : "steady");
  replace_all(t, "{side}", side_word(side));
  replace_all(t, "{other}", side_word(-side));
  replace_all(t, "{lead}", side_word(a.lead));
  replace_all(t, "{unlead}", side_word(-a.lead));
  replace_all(t, "{dir}", a.family == Family::kCircleClockwise ? "clockwise" : "counterclockwise");
  replace_all(t, "{pos}", subj.pos);
  replace_all(t, "{times}", times_word(a.repetitions));
  replace_all(t, "{timesopt}", a.repetitions == 1 ? "" : " " + times_word(a.repetitions));
  replace_all(t, "{n}", number_word(a.repetitions));
  replace_all(t, "{njumps}", a.repetitions == 1 ? "a jump" : std::string(number_word(a.repetitions)) + " jumps");
  replace_all(t, "{nsquats}",
              a.repetitions == 1 ? "a squat" : std::string(number_word(a.repetitions)) + " squats");
  return t;
}

// ---- POS lexicon ---------------------------------------------------------------------------

struct Entry {
  const char* lemma;
  const char* pos;
};

const std::map<std::string, Entry>& lexicon() {
  static const std::map<std::string, Entry> m = {
      {"a", {"a", "DET"}}, {"an", {"an", "DET"}}, {"the", {"the", "DET"}},
      {"his", {"his", "DET"}}, {"her", {"her", "DET"}}, {"their", {"their", "DET"}},
      {"both", {"both", "DET"}}, {"several", {"several", "ADJ"}},
      {"someone", {"someone", "PRON"}}, {"something", {"something", "PRON"}},
      {"person", {"person", "NOUN"}}, {"man", {"man", "NOUN"}}, {"woman", {"woman", "NOUN"}},
      {"hand", {"hand", "NOUN"}}, {"hands", {"hand", "NOUN"}}, {"arm", {"arm", "NOUN"}},
      {"arms", {"arm", "NOUN"}}, {"leg", {"leg", "NOUN"}}, {"legs", {"leg", "NOUN"}},
      {"foot", {"foot", "NOUN"}}, {"feet", {"foot", "NOUN"}}, {"knees", {"knee", "NOUN"}},
      {"head", {"head", "NOUN"}}, {"chest", {"chest", "NOUN"}}, {"body", {"body", "NOUN"}},
      {"waist", {"waist", "NOUN"}}, {"side", {"side", "NOUN"}}, {"sides", {"side", "NOUN"}},
      {"shoulder", {"shoulder", "NOUN"}}, {"height", {"height", "NOUN"}},
      {"circle", {"circle", "NOUN"}}, {"direction", {"direction", "NOUN"}},
      {"pace", {"pace", "NOUN"}}, {"obstacle", {"obstacle", "NOUN"}}, {"object", {"object", "NOUN"}},
      {"ground", {"ground", "NOUN"}}, {"place", {"place", "NOUN"}}, {"way", {"way", "NOUN"}},
      {"front", {"front", "NOUN"}}, {"times", {"time", "NOUN"}}, {"jack", {"jack", "NOUN"}},
      {"jacks", {"jack", "NOUN"}}, {"jumping", {"jumping", "NOUN"}}, {"jump", {"jump", "NOUN"}},
      {"jumps", {"jump", "NOUN"}}, {"squat", {"squat", "NOUN"}}, {"squats", {"squat", "NOUN"}},
      {"bow", {"bow", "NOUN"}}, {"kick", {"kick", "NOUN"}}, {"turn", {"turn", "NOUN"}},
      {"steps", {"step", "NOUN"}}, {"hello", {"hello", "INTJ"}},
      {"walks", {"walk", "VERB"}}, {"walking", {"walk", "VERB"}}, {"jogs", {"jog", "VERB"}},
      {"jogging", {"jog", "VERB"}}, {"runs", {"run", "VERB"}}, {"moves", {"move", "VERB"}},
      {"takes", {"take", "VERB"}}, {"turns", {"turn", "VERB"}}, {"makes", {"make", "VERB"}},
      {"spins", {"spin", "VERB"}}, {"faces", {"face", "VERB"}}, {"circles", {"circle", "VERB"}},
      {"stepping", {"step", "VERB"}}, {"shuffles", {"shuffle", "VERB"}},
      {"sidesteps", {"sidestep", "VERB"}}, {"leaps", {"leap", "VERB"}}, {"hops", {"hop", "VERB"}},
      {"does", {"do", "VERB"}}, {"performs", {"perform", "VERB"}}, {"bends", {"bend", "VERB"}},
      {"crouches", {"crouch", "VERB"}}, {"stands", {"stand", "VERB"}}, {"bows", {"bow", "VERB"}},
      {"leans", {"lean", "VERB"}}, {"claps", {"clap", "VERB"}}, {"raises", {"raise", "VERB"}},
      {"lifts", {"lift", "VERB"}}, {"stretches", {"stretch", "VERB"}}, {"reaches", {"reach", "VERB"}},
      {"holds", {"hold", "VERB"}}, {"spreads", {"spread", "VERB"}}, {"extends", {"extend", "VERB"}},
      {"spreading", {"spread", "VERB"}}, {"waves", {"wave", "VERB"}}, {"wave", {"wave", "VERB"}},
      {"uses", {"use", "VERB"}}, {"kicks", {"kick", "VERB"}}, {"balances", {"balance", "VERB"}},
      {"is", {"be", "AUX"}},
      {"forward", {"forward", "ADV"}}, {"backward", {"backward", "ADV"}},
      {"backwards", {"backwards", "ADV"}}, {"back", {"back", "ADV"}}, {"ahead", {"ahead", "ADV"}},
      {"straight", {"straight", "ADV"}}, {"sideways", {"sideways", "ADV"}},
      {"slowly", {"slowly", "ADV"}}, {"quickly", {"quickly", "ADV"}}, {"then", {"then", "ADV"}},
      {"first", {"first", "ADV"}}, {"afterwards", {"afterwards", "ADV"}},
      {"up", {"up", "ADV"}}, {"down", {"down", "ADV"}}, {"around", {"around", "ADV"}},
      {"once", {"once", "ADV"}}, {"twice", {"twice", "ADV"}}, {"high", {"high", "ADV"}},
      {"upward", {"upward", "ADV"}}, {"out", {"out", "ADV"}}, {"wide", {"wide", "ADV"}},
      {"together", {"together", "ADV"}}, {"all", {"all", "ADV"}}, {"off", {"off", "ADP"}},
      {"with", {"with", "ADP"}}, {"in", {"in", "ADP"}}, {"to", {"to", "ADP"}}, {"on", {"on", "ADP"}},
      {"over", {"over", "ADP"}}, {"above", {"above", "ADP"}}, {"of", {"of", "ADP"}},
      {"at", {"at", "ADP"}}, {"from", {"from", "ADP"}}, {"while", {"while", "SCONJ"}},
      {"and", {"and", "CCONJ"}},
      {"slow", {"slow", "ADJ"}}, {"fast", {"fast", "ADJ"}}, {"steady", {"steady", "ADJ"}},
      {"half", {"half", "ADJ"}}, {"other", {"other", "ADJ"}},
      {"one", {"one", "NUM"}}, {"two", {"two", "NUM"}}, {"three", {"three", "NUM"}},
      {"four", {"four", "NUM"}}, {"five", {"five", "NUM"}}, {"six", {"six", "NUM"}},
      {"seven", {"seven", "NUM"}}, {"eight", {"eight", "NUM"}}, {"nine", {"nine", "NUM"}},
      {"ten", {"ten", "NUM"}}, {"eleven", {"eleven", "NUM"}}, {"twelve", {"twelve", "NUM"}},
  };
  return m;
}

// Words whose POS depends on the neighbours.
bool is_direction_word(const std::string& w) {
  return w == "left" || w == "right" || w == "clockwise" || w == "counterclockwise";
}
// Nouns after a determiner, number or adjective; verbs otherwise.
const std::map<std::string, const char*>& verb_noun_words() {
  static const std::map<std::string, const char*> m = {
      {"steps", "step"}, {"jumps", "jump"}, {"squats", "squat"}, {"bows", "bow"},
      {"turns", "turn"}, {"kicks", "kick"}, {"waves", "wave"}, {"claps", "clap"}, {"circles", "circle"}};
  return m;
}

}  // namespace

std::vector<std::string> pos_tokens(const std::string& sentence) {
  std::vector<std::string> words;
  std::string cur;
  for (char ch : sentence) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (ch == '-') continue;  // hyphens are removed before parsing
    if (std::isalpha(c)) {
      cur.push_back(static_cast<char>(std::tolower(c)));
    } else {
      if (!cur.empty()) words.push_back(cur);
      cur.clear();
    }
  }
  if (!cur.empty()) words.push_back(cur);
  const auto& lex = lexicon();
  std::vector<std::string> pos(words.size()), lemma(words.size());
  for (size_t i = 0; i < words.size(); ++i) {
    if (is_direction_word(words[i])) continue;
    auto it = lex.find(words[i]);
    if (it == lex.end())
      throw Error("pos_tokens: word '" + words[i] + "' of \"" + sentence + "\" is not in the lexicon");
    lemma[i] = it->second.lemma;
    pos[i] = it->second.pos;
    auto vn = verb_noun_words().find(words[i]);
    if (vn != verb_noun_words().end()) {
      const bool after_det = i > 0 && (pos[i - 1] == "DET" || pos[i - 1] == "NUM" || pos[i - 1] == "ADJ");
      lemma[i] = vn->second;
      pos[i] = after_det ? "NOUN" : "VERB";
    }
  }
  for (size_t i = 0; i < words.size(); ++i) {
    if (!is_direction_word(words[i])) continue;
    lemma[i] = words[i];  // 'left' is never lemmatised (to 'leave')
    const bool next_noun = i + 1 < words.size() && pos[i + 1] == "NOUN";
    const bool after_the = i > 0 && (words[i - 1] == "the" || pos[i - 1] == "DET");
    pos[i] = next_noun ? "ADJ" : after_the ? "NOUN" : "ADV";
  }
  std::vector<std::string> out;
  for (size_t i = 0; i < words.size(); ++i) out.push_back(lemma[i] + "/" + pos[i]);
  return out;
}

std::vector<Caption> make_captions(const ClipSpec& spec) {
  if (spec.actions.empty()) throw Error("make_captions: the clip has no actions");
  if (spec.caption_choice.size() < 16)
    throw Error("make_captions: expected 16 caption picks, got " +
                std::to_string(spec.caption_choice.size()));
  const auto& ch = spec.caption_choice;
  std::vector<Caption> out;
  std::set<std::string> seen;
  const int n_subj = static_cast<int>(std::size(kSubjects));
  const std::vector<std::string> connectors = {" then ", " and then ", ", then ", " and afterwards "};
  for (int c = 0; c < 3; ++c) {
    const Subject& subj = kSubjects[(ch[0] + 5 * c) % n_subj];
    std::string text;
    for (int attempt = 0; attempt < 8; ++attempt) {
      std::vector<std::string> vps;
      for (size_t k = 0; k < spec.actions.size(); ++k) {
        const auto t = templates(spec.actions[k]);
        const int n_t = static_cast<int>(t.size());
        vps.push_back(fill(t[(ch[1 + k] + c + attempt) % n_t], spec.actions[k], subj));
      }
      if (vps.size() == 1) {
        text = std::string(subj.noun) + " " + vps[0];
      } else {
        const bool first = (ch[4] + c) % 4 == 3;
        text = std::string(subj.noun) + (first ? " first " : " ") + vps[0] +
               connectors[(ch[3] + c) % connectors.size()] + vps[1];
      }
      if (ch[5 + c] % 3 != 0) text += ".";
      if (!seen.count(text)) break;
    }
    seen.insert(text);
    Caption cap;
    cap.text = text;
    cap.tokens = pos_tokens(text);
    out.push_back(cap);
  }
  return out;
}

}  // namespace synth
}  // namespace motion
