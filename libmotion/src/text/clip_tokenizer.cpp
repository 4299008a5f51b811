#include "motion/text/clip_tokenizer.h"

#include <unicode/uchar.h>
#include <unicode/unorm2.h>
#include <unicode/ustring.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <limits>
#include <mutex>
#include <unordered_map>

#include "motion/core/error.h"

namespace motion {
namespace {

struct EntityEntry {
  const char* name;
  const char* value;
};
struct CharrefEntry {
  char32_t code;
  char32_t value;
};
#include "html_entities_table.inc"

using U32 = std::u32string;

// ---------------------------------------------------------------------------------------------
// UTF-8 <-> UTF-32 <-> UTF-16

U32 utf8_to_u32(const std::string& s) {
  U32 out;
  out.reserve(s.size());
  size_t i = 0;
  const auto bad = [&](size_t at) {
    throw Error("invalid UTF-8 at byte " + std::to_string(at) + " of a " +
                std::to_string(s.size()) + "-byte text");
  };
  while (i < s.size()) {
    const unsigned char b0 = s[i];
    if (b0 < 0x80) {
      out.push_back(b0);
      ++i;
      continue;
    }
    int n = 0;
    char32_t cp = 0;
    char32_t min = 0;
    if ((b0 & 0xE0) == 0xC0)
      n = 1, cp = b0 & 0x1F, min = 0x80;
    else if ((b0 & 0xF0) == 0xE0)
      n = 2, cp = b0 & 0x0F, min = 0x800;
    else if ((b0 & 0xF8) == 0xF0)
      n = 3, cp = b0 & 0x07, min = 0x10000;
    else
      bad(i);
    if (i + n >= s.size()) bad(i);
    for (int k = 1; k <= n; ++k) {
      const unsigned char b = s[i + k];
      if ((b & 0xC0) != 0x80) bad(i);
      cp = (cp << 6) | (b & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) bad(i);
    out.push_back(cp);
    i += n + 1;
  }
  return out;
}

void append_utf8(std::string& out, char32_t c) {
  if (c < 0x80) {
    out.push_back(static_cast<char>(c));
  } else if (c < 0x800) {
    out.push_back(static_cast<char>(0xC0 | (c >> 6)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  } else if (c < 0x10000) {
    out.push_back(static_cast<char>(0xE0 | (c >> 12)));
    out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  } else {
    out.push_back(static_cast<char>(0xF0 | (c >> 18)));
    out.push_back(static_cast<char>(0x80 | ((c >> 12) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  }
}

std::string u32_to_utf8(const char32_t* s, size_t n) {
  std::string out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) append_utf8(out, s[i]);
  return out;
}
std::string u32_to_utf8(const U32& s) { return u32_to_utf8(s.data(), s.size()); }

std::u16string u32_to_u16(const U32& s) {
  std::u16string out;
  out.reserve(s.size());
  for (char32_t c : s) {
    if (c < 0x10000) {
      out.push_back(static_cast<char16_t>(c));
    } else {
      c -= 0x10000;
      out.push_back(static_cast<char16_t>(0xD800 + (c >> 10)));
      out.push_back(static_cast<char16_t>(0xDC00 + (c & 0x3FF)));
    }
  }
  return out;
}

U32 u16_to_u32(const char16_t* s, size_t n) {
  U32 out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    char32_t c = s[i];
    if (c >= 0xD800 && c < 0xDC00 && i + 1 < n && s[i + 1] >= 0xDC00 && s[i + 1] < 0xE000) {
      c = 0x10000 + ((c - 0xD800) << 10) + (s[i + 1] - 0xDC00);
      ++i;
    }
    out.push_back(c);
  }
  return out;
}

void check_icu(UErrorCode status, const char* what) {
  if (U_FAILURE(status))
    throw Error(std::string("ICU ") + what + " failed: " + u_errorName(status));
}

U32 normalize(const U32& s, bool nfkc) {
  UErrorCode st = U_ZERO_ERROR;
  const UNormalizer2* norm = nfkc ? unorm2_getNFKCInstance(&st) : unorm2_getNFCInstance(&st);
  check_icu(st, "normalizer");
  const std::u16string src = u32_to_u16(s);
  std::u16string dst(src.size() * 3 + 16, u'\0');
  const auto* usrc = reinterpret_cast<const UChar*>(src.data());
  int32_t n =
      unorm2_normalize(norm, usrc, static_cast<int32_t>(src.size()),
                       reinterpret_cast<UChar*>(dst.data()), static_cast<int32_t>(dst.size()), &st);
  if (st == U_BUFFER_OVERFLOW_ERROR) {
    st = U_ZERO_ERROR;
    dst.assign(static_cast<size_t>(n), u'\0');
    n = unorm2_normalize(norm, usrc, static_cast<int32_t>(src.size()),
                         reinterpret_cast<UChar*>(dst.data()), n, &st);
  }
  check_icu(st, "normalize");
  return u16_to_u32(dst.data(), static_cast<size_t>(n));
}

// Python's str.lower: full (SpecialCasing) lowercase with the Final_Sigma context and no
// language tailoring, which is ICU's root-locale lowercase.
U32 python_lower(const U32& s) {
  const std::u16string src = u32_to_u16(s);
  std::u16string dst(src.size() + 16, u'\0');
  UErrorCode st = U_ZERO_ERROR;
  const auto* usrc = reinterpret_cast<const UChar*>(src.data());
  int32_t n = u_strToLower(reinterpret_cast<UChar*>(dst.data()), static_cast<int32_t>(dst.size()),
                           usrc, static_cast<int32_t>(src.size()), "", &st);
  if (st == U_BUFFER_OVERFLOW_ERROR) {
    st = U_ZERO_ERROR;
    dst.assign(static_cast<size_t>(n), u'\0');
    n = u_strToLower(reinterpret_cast<UChar*>(dst.data()), n, usrc,
                     static_cast<int32_t>(src.size()), "", &st);
  }
  check_icu(st, "lowercase");
  return u16_to_u32(dst.data(), static_cast<size_t>(n));
}

// Python's str.isspace (also what \s matches after ftfy removed U+001C..U+001F): bidirectional
// class WS, B or S, or general category Zs.
bool is_space(char32_t c) {
  if (c < 0x80) return c == ' ' || (c >= 0x09 && c <= 0x0D) || (c >= 0x1C && c <= 0x1F);
  const auto dir = u_charDirection(static_cast<UChar32>(c));
  return dir == U_WHITE_SPACE_NEUTRAL || dir == U_BLOCK_SEPARATOR || dir == U_SEGMENT_SEPARATOR ||
         u_charType(static_cast<UChar32>(c)) == U_SPACE_SEPARATOR;
}

bool is_letter(char32_t c) {
  if (c < 0x80) return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
  switch (u_charType(static_cast<UChar32>(c))) {
    case U_UPPERCASE_LETTER:
    case U_LOWERCASE_LETTER:
    case U_TITLECASE_LETTER:
    case U_MODIFIER_LETTER:
    case U_OTHER_LETTER:
      return true;
    default:
      return false;
  }
}

bool is_number(char32_t c) {
  if (c < 0x80) return c >= '0' && c <= '9';
  switch (u_charType(static_cast<UChar32>(c))) {
    case U_DECIMAL_DIGIT_NUMBER:
    case U_LETTER_NUMBER:
    case U_OTHER_NUMBER:
      return true;
    default:
      return false;
  }
}

// ---------------------------------------------------------------------------------------------
// HTML entities

template <size_t N>
const char* find_entity(const EntityEntry (&table)[N], const std::string& name) {
  const auto* end = table + N;
  const auto* it =
      std::lower_bound(table, end, name, [](const EntityEntry& e, const std::string& k) {
        return std::strcmp(e.name, k.c_str()) < 0;
      });
  if (it != end && name == it->name) return it->value;
  return nullptr;
}

bool is_invalid_codepoint(uint64_t n) {
  return (n >= 0x1 && n <= 0x8) || n == 0xB || (n >= 0xE && n <= 0x1F) ||
         (n >= 0x7F && n <= 0x9F) || (n >= 0xFDD0 && n <= 0xFDEF) ||
         (n <= 0x10FFFF && (n & 0xFFFE) == 0xFFFE);
}

// Python html._replace_charref for a numeric reference (digits without '&#' and ';').
U32 numeric_charref(const U32& digits, int base) {
  uint64_t num = 0;
  for (char32_t c : digits) {
    const int d = c <= '9' ? c - '0' : (c | 0x20) - 'a' + 10;
    if (num <= 0x10FFFF) num = num * base + d;  // saturates above the Unicode range
  }
  for (const auto& e : kInvalidCharrefs)
    if (e.code == num) return U32(1, e.value);
  if ((num >= 0xD800 && num <= 0xDFFF) || num > 0x10FFFF) return U32(1, 0xFFFD);
  if (is_invalid_codepoint(num)) return U32();
  return U32(1, static_cast<char32_t>(num));
}

bool is_digit(char32_t c) { return c >= '0' && c <= '9'; }
bool is_hex(char32_t c) { return is_digit(c) || ((c | 0x20) >= 'a' && (c | 0x20) <= 'f'); }
bool is_alnum_ascii(char32_t c) { return is_digit(c) || ((c | 0x20) >= 'a' && (c | 0x20) <= 'z'); }

// Python's html.unescape on UTF-32.
U32 html_unescape32(const U32& s) {
  if (s.find(U'&') == U32::npos) return s;
  U32 out;
  out.reserve(s.size());
  size_t i = 0;
  while (i < s.size()) {
    if (s[i] != U'&') {
      out.push_back(s[i++]);
      continue;
    }
    const size_t p = i + 1;
    if (p < s.size() && s[p] == U'#') {
      size_t q = p + 1;
      int base = 10;
      if (q < s.size() && (s[q] == U'x' || s[q] == U'X')) base = 16, ++q;
      size_t r = q;
      while (r < s.size() && (base == 16 ? is_hex(s[r]) : is_digit(s[r]))) ++r;
      if (r == q) {  // "&#" or "&#x" without digits: no match at this '&'
        out.push_back(s[i++]);
        continue;
      }
      out += numeric_charref(s.substr(q, r - q), base);
      if (r < s.size() && s[r] == U';') ++r;
      i = r;
      continue;
    }
    size_t r = p;
    while (r < s.size() && r - p < 32) {
      const char32_t c = s[r];
      if (c == U'\t' || c == U'\n' || c == U'\f' || c == U' ' || c == U'<' || c == U'&' ||
          c == U'#' || c == U';')
        break;
      ++r;
    }
    if (r == p) {
      out.push_back(s[i++]);
      continue;
    }
    if (r < s.size() && s[r] == U';') ++r;
    const U32 name = s.substr(p, r - p);
    if (const char* v = find_entity(kHtml5Entities, u32_to_utf8(name))) {
      out += utf8_to_u32(v);
    } else {
      bool found = false;
      for (size_t x = name.size() - 1; x >= 2 && x < name.size(); --x) {
        if (const char* pv = find_entity(kHtml5Entities, u32_to_utf8(name.data(), x))) {
          out += utf8_to_u32(pv);
          out.append(name, x, U32::npos);
          found = true;
          break;
        }
      }
      if (!found) {
        out.push_back(U'&');
        out += name;
      }
    }
    i = r;
  }
  return out;
}

// ftfy's unescape_html: only `&#?[0-9A-Za-z]{1,24};`, named ones from the HTML5 list (with ';')
// plus all-caps spellings, numeric ones only when html.unescape consumes the ';'.
U32 ftfy_unescape_html(const U32& s) {
  if (s.find(U'&') == U32::npos) return s;
  U32 out;
  size_t i = 0;
  while (i < s.size()) {
    if (s[i] == U'&') {
      size_t p = i + 1;
      const bool numeric = p < s.size() && s[p] == U'#';
      if (numeric) ++p;
      size_t r = p;
      while (r < s.size() && is_alnum_ascii(s[r])) ++r;
      if (r > p && r - p <= 24 && r < s.size() && s[r] == U';') {
        const U32 match = s.substr(i, r + 1 - i);
        const std::string name = u32_to_utf8(match.data() + 1, match.size() - 1);  // "amp;"
        const char* v = numeric ? nullptr : find_entity(kHtml5Entities, name);
        if (!v && !numeric) v = find_entity(kUpperEntities, name);
        if (v) {
          out += utf8_to_u32(v);
        } else if (numeric) {
          const U32 un = html_unescape32(match);
          out += un.find(U';') != U32::npos ? match : un;
        } else {
          out += match;
        }
        i = r + 1;
        continue;
      }
    }
    out.push_back(s[i++]);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// ftfy fixes

// Windows-1252 with the five undefined bytes read as Latin-1 (ftfy's "sloppy-windows-1252").
char32_t cp1252_decode(uint8_t b) {
  if (b >= 0x80 && b <= 0x9F)
    for (const auto& e : kInvalidCharrefs)
      if (e.code == b) return e.value;
  return b;
}
// The byte that decodes to `c`, or -1.
int cp1252_encode(char32_t c) {
  if (c < 0x80 || (c >= 0xA0 && c <= 0xFF)) return static_cast<int>(c);
  for (int b = 0x80; b <= 0x9F; ++b)
    if (cp1252_decode(static_cast<uint8_t>(b)) == c) return b;
  return -1;
}

// If s[i..] spells a complete UTF-8 sequence (2..4 bytes) in the Windows-1252 alphabet, returns
// its code point and sets `len`; else 0.
char32_t mojibake_at(const U32& s, size_t i, size_t& len) {
  const int b0 = cp1252_encode(s[i]);
  int n = 0;
  char32_t cp = 0;
  if (b0 >= 0xC2 && b0 <= 0xDF)
    n = 1, cp = b0 & 0x1F;
  else if (b0 >= 0xE0 && b0 <= 0xEF)
    n = 2, cp = b0 & 0x0F;
  else if (b0 >= 0xF0 && b0 <= 0xF4)
    n = 3, cp = b0 & 0x07;
  else
    return 0;
  if (i + n >= s.size()) return 0;
  for (int k = 1; k <= n; ++k) {
    const int b = cp1252_encode(s[i + k]);
    if (b < 0x80 || b > 0xBF) return 0;
    cp = (cp << 6) | (b & 0x3F);
  }
  if ((n == 2 && cp < 0x800) || (n == 3 && (cp < 0x10000 || cp > 0x10FFFF)) ||
      (cp >= 0xD800 && cp <= 0xDFFF))
    return 0;
  len = static_cast<size_t>(n) + 1;
  return cp;
}

// ftfy fix_encoding, restricted to UTF-8 that was decoded as Latin-1 / Windows-1252: first the
// whole text re-encoded at once, else each embedded sequence (decode_inconsistent_utf8).
U32 fix_encoding(U32 s) {
  for (int step = 0; step < 8; ++step) {
    bool any = false;
    size_t len = 0;
    for (size_t i = 0; i < s.size() && !any; ++i) any = s[i] >= 0x80 && mojibake_at(s, i, len);
    if (!any) return s;
    bool whole = true;
    std::string bytes;
    for (char32_t c : s) {
      const int b = cp1252_encode(c);
      if (b < 0) {
        whole = false;
        break;
      }
      bytes.push_back(static_cast<char>(b));
    }
    if (whole) {
      try {
        s = utf8_to_u32(bytes);
        continue;
      } catch (const Error&) {
      }
    }
    U32 out;
    for (size_t i = 0; i < s.size();) {
      size_t n = 0;
      const char32_t cp = s[i] >= 0x80 ? mojibake_at(s, i, n) : 0;
      if (cp) {
        out.push_back(cp);
        i += n;
      } else {
        out.push_back(s[i++]);
      }
    }
    if (out == s) return s;
    s = std::move(out);
  }
  return s;
}

U32 fix_c1_controls(U32 s) {
  for (char32_t& c : s)
    if (c >= 0x80 && c <= 0x9F) c = cp1252_decode(static_cast<uint8_t>(c));
  return s;
}

const char32_t* ligature(char32_t c) {
  switch (c) {
    case 0x0132:
      return U"IJ";
    case 0x0133:
      return U"ij";
    case 0x0149:
      return U"\u02BCn";
    case 0x01F1:
      return U"DZ";
    case 0x01F2:
      return U"Dz";
    case 0x01F3:
      return U"dz";
    case 0x01C4:
      return U"D\u017D";
    case 0x01C5:
      return U"D\u017E";
    case 0x01C6:
      return U"d\u017E";
    case 0x01C7:
      return U"LJ";
    case 0x01C8:
      return U"Lj";
    case 0x01C9:
      return U"lj";
    case 0x01CA:
      return U"NJ";
    case 0x01CB:
      return U"Nj";
    case 0x01CC:
      return U"nj";
    case 0xFB00:
      return U"ff";
    case 0xFB01:
      return U"fi";
    case 0xFB02:
      return U"fl";
    case 0xFB03:
      return U"ffi";
    case 0xFB04:
      return U"ffl";
    case 0xFB05:
      return U"\u017Ft";
    case 0xFB06:
      return U"st";
    default:
      return nullptr;
  }
}

// ftfy's WIDTH_MAP: U+3000 -> ' ' and NFKC of every changed character in U+FF01..U+FFEF.
const std::array<U32, 0xFFF0 - 0xFF01>& width_map() {
  static const auto table = [] {
    std::array<U32, 0xFFF0 - 0xFF01> t;
    for (char32_t c = 0xFF01; c < 0xFFF0; ++c) {
      const U32 one(1, c);
      U32 alt = normalize(one, true);
      if (alt != one) t[c - 0xFF01] = std::move(alt);
    }
    return t;
  }();
  return table;
}

bool is_removed_control(char32_t c) {
  return c <= 0x08 || c == 0x0B || (c >= 0x0E && c <= 0x1F) || c == 0x7F ||
         (c >= 0x206A && c <= 0x206F) || c == 0xFEFF || (c >= 0xFFF9 && c <= 0xFFFC);
}

// The per-character fixers: ligatures, width, quotes, line breaks, terminal escapes, controls.
U32 fix_characters(const U32& s) {
  const auto& wmap = width_map();
  U32 a;
  a.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const char32_t c = s[i];
    if (const char32_t* lig = ligature(c)) {
      a += lig;
    } else if (c == 0x3000) {
      a.push_back(U' ');
    } else if (c >= 0xFF01 && c < 0xFFF0 && !wmap[c - 0xFF01].empty()) {
      a += wmap[c - 0xFF01];
    } else {
      a.push_back(c);
    }
  }
  // uncurl_quotes (the double quotes first, as ftfy does; the sets are disjoint)
  for (char32_t& c : a) {
    if (c >= 0x201C && c <= 0x201F)
      c = U'"';
    else if (c == 0x02BC || (c >= 0x2018 && c <= 0x201B))
      c = U'\'';
  }
  // fix_line_breaks
  U32 b;
  b.reserve(a.size());
  for (size_t i = 0; i < a.size(); ++i) {
    const char32_t c = a[i];
    if (c == U'\r') {
      b.push_back(U'\n');
      if (i + 1 < a.size() && a[i + 1] == U'\n') ++i;
    } else if (c == 0x2028 || c == 0x2029 || c == 0x85) {
      b.push_back(U'\n');
    } else {
      b.push_back(c);
    }
  }
  // remove_terminal_escapes: \x1b\[[0-9;]*[a-zA-Z]
  U32 d;
  d.reserve(b.size());
  for (size_t i = 0; i < b.size(); ++i) {
    if (b[i] == 0x1B && i + 1 < b.size() && b[i + 1] == U'[') {
      size_t j = i + 2;
      while (j < b.size() && (is_digit(b[j]) || b[j] == U';')) ++j;
      if (j < b.size() && b[j] < 0x80 && ((b[j] | 0x20) >= 'a' && (b[j] | 0x20) <= 'z')) {
        i = j;
        continue;
      }
    }
    d.push_back(b[i]);
  }
  // remove_control_chars
  d.erase(std::remove_if(d.begin(), d.end(), is_removed_control), d.end());
  return d;
}

U32 fix_segment(U32 s, bool unescape) {
  for (int iter = 0; iter < 16; ++iter) {
    const U32 orig = s;
    if (unescape) s = ftfy_unescape_html(s);
    s = fix_encoding(std::move(s));
    s = fix_c1_controls(std::move(s));
    s = fix_characters(s);
    s = normalize(s, false);
    if (s == orig) break;
  }
  return s;
}

U32 fix_text32(const U32& text) {
  U32 out;
  bool unescape = true;  // ftfy's "auto": off from the first segment holding '<' on
  size_t pos = 0;
  while (pos < text.size()) {
    size_t brk = text.find(U'\n', pos);
    brk = brk == U32::npos ? text.size() : brk + 1;
    const U32 segment = text.substr(pos, brk - pos);
    if (segment.find(U'<') != U32::npos) unescape = false;
    out += fix_segment(segment, unescape);
    pos = brk;
  }
  return out;
}

U32 strip_space(const U32& s) {
  size_t b = 0, e = s.size();
  while (b < e && is_space(s[b])) ++b;
  while (e > b && is_space(s[e - 1])) --e;
  return s.substr(b, e - b);
}

U32 clean_text32(const std::string& text) {
  U32 s = fix_text32(utf8_to_u32(text));
  s = strip_space(html_unescape32(html_unescape32(s)));
  U32 collapsed;
  collapsed.reserve(s.size());
  for (size_t i = 0; i < s.size();) {
    if (is_space(s[i])) {
      collapsed.push_back(U' ');
      while (i < s.size() && is_space(s[i])) ++i;
    } else {
      collapsed.push_back(s[i++]);
    }
  }
  return python_lower(strip_space(collapsed));
}

bool starts_with_at(const U32& s, size_t i, const char32_t* lit) {
  for (size_t k = 0; lit[k]; ++k)
    if (i + k >= s.size() || s[i + k] != lit[k]) return false;
  return true;
}

// regex.findall(pat, s) with CLIP's pat, on UTF-32; returns [begin, end) pairs.
std::vector<std::pair<size_t, size_t>> pre_tokenize32(const U32& s) {
  static const char32_t* const kSpecial[] = {U"<|startoftext|>", U"<|endoftext|>"};
  static const char32_t* const kContractions[] = {U"'s", U"'t",  U"'re", U"'ve",
                                                  U"'m", U"'ll", U"'d"};
  std::vector<std::pair<size_t, size_t>> out;
  size_t i = 0;
  while (i < s.size()) {
    size_t end = 0;
    for (const char32_t* lit : kSpecial)
      if (!end && starts_with_at(s, i, lit)) end = i + std::char_traits<char32_t>::length(lit);
    if (!end && s[i] == U'\'') {
      for (const char32_t* lit : kContractions)
        if (!end && starts_with_at(s, i, lit)) end = i + std::char_traits<char32_t>::length(lit);
    }
    if (!end && is_letter(s[i])) {
      end = i + 1;
      while (end < s.size() && is_letter(s[end])) ++end;
    }
    if (!end && is_number(s[i])) end = i + 1;
    if (!end && !is_space(s[i])) {
      end = i + 1;
      while (end < s.size() && !is_space(s[end]) && !is_letter(s[end]) && !is_number(s[end])) ++end;
    }
    if (end) {
      out.emplace_back(i, end);
      i = end;
    } else {
      ++i;  // whitespace: no alternative matches here
    }
  }
  return out;
}

// GPT-2's bytes_to_unicode, as UTF-8 strings, and the order in which the vocabulary lists them.
struct ByteAlphabet {
  std::array<std::string, 256> symbol;
  std::array<int, 256> order;  // order[k] = the byte with vocabulary id k
  std::unordered_map<std::string, uint8_t> to_byte;
  ByteAlphabet() {
    int k = 0;
    std::array<bool, 256> printable{};
    for (int b = 0; b < 256; ++b) {
      printable[b] = (b >= '!' && b <= '~') || (b >= 0xA1 && b <= 0xAC) || (b >= 0xAE && b <= 0xFF);
      if (printable[b]) order[k++] = b;
    }
    int extra = 0;
    for (int b = 0; b < 256; ++b) {
      std::string sym;
      if (printable[b]) {
        append_utf8(sym, static_cast<char32_t>(b));
      } else {
        order[k++] = b;
        append_utf8(sym, static_cast<char32_t>(256 + extra++));
      }
      symbol[b] = sym;
      to_byte[sym] = static_cast<uint8_t>(b);
    }
  }
};

const ByteAlphabet& byte_alphabet() {
  static const ByteAlphabet a;
  return a;
}

std::string read_gzip(const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) throw Error("cannot open CLIP vocabulary '" + path + "'");
  std::string out;
  char buf[1 << 16];
  int n;
  while ((n = gzread(f, buf, sizeof(buf))) > 0) out.append(buf, static_cast<size_t>(n));
  int errnum = 0;
  const char* msg = gzerror(f, &errnum);
  const std::string err = (n < 0 && msg) ? msg : "";
  gzclose(f);
  if (n < 0) throw Error("reading CLIP vocabulary '" + path + "': " + err);
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

std::string html_unescape(const std::string& text) {
  return u32_to_utf8(html_unescape32(utf8_to_u32(text)));
}
std::string clip_fix_text(const std::string& text) {
  return u32_to_utf8(fix_text32(utf8_to_u32(text)));
}
std::string clip_clean_text(const std::string& text) { return u32_to_utf8(clean_text32(text)); }

std::vector<std::string> clip_pre_tokenize(const std::string& cleaned) {
  const U32 s = utf8_to_u32(cleaned);
  std::vector<std::string> out;
  for (const auto& [b, e] : pre_tokenize32(s)) out.push_back(u32_to_utf8(s.data() + b, e - b));
  return out;
}

struct ClipTokenizer::Impl {
  std::vector<std::string> vocab;                // id -> token string
  std::unordered_map<std::string, int> encoder;  // token string -> id
  std::unordered_map<std::string, int> ranks;    // "a b" -> merge rank
  mutable std::mutex mu;
  mutable std::unordered_map<std::string, std::vector<int>> cache;  // piece -> ids

  std::vector<int> bpe(const std::string& piece) const;
};

ClipTokenizer::ClipTokenizer(const std::string& merges_path) : impl_(std::make_unique<Impl>()) {
  constexpr int kMerges = 49152 - 256 - 2;  // merges[1 : 49152-256-2+1] in simple_tokenizer.py
  const std::string text = read_gzip(merges_path);
  std::vector<std::pair<std::string, std::string>> merges;
  merges.reserve(kMerges);
  size_t pos = text.find('\n');  // line 0 is the "#version" header
  if (pos == std::string::npos)
    throw Error("CLIP vocabulary '" + merges_path + "': no merges after the header line");
  ++pos;
  while (pos <= text.size() && static_cast<int>(merges.size()) < kMerges) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string line = text.substr(pos, eol - pos);
    const size_t sp = line.find(' ');
    if (sp == std::string::npos || sp == 0 || sp + 1 >= line.size() ||
        line.find(' ', sp + 1) != std::string::npos)
      throw Error("CLIP vocabulary '" + merges_path + "': line " +
                  std::to_string(merges.size() + 2) + " is not a merge 'a b': '" + line + "'");
    merges.emplace_back(line.substr(0, sp), line.substr(sp + 1));
    pos = eol + 1;
  }
  if (static_cast<int>(merges.size()) != kMerges)
    throw Error("CLIP vocabulary '" + merges_path + "': expected " + std::to_string(kMerges) +
                " merges, got " + std::to_string(merges.size()));
  const auto& alpha = byte_alphabet();
  auto& v = impl_->vocab;
  v.reserve(kVocabSize);
  for (int k = 0; k < 256; ++k) v.push_back(alpha.symbol[alpha.order[k]]);
  for (int k = 0; k < 256; ++k) v.push_back(alpha.symbol[alpha.order[k]] + "</w>");
  for (size_t r = 0; r < merges.size(); ++r) {
    v.push_back(merges[r].first + merges[r].second);
    impl_->ranks.emplace(merges[r].first + " " + merges[r].second, static_cast<int>(r));
  }
  v.push_back("<|startoftext|>");
  v.push_back("<|endoftext|>");
  for (size_t id = 0; id < v.size(); ++id) impl_->encoder.emplace(v[id], static_cast<int>(id));
  impl_->cache["<|startoftext|>"] = {kSot};
  impl_->cache["<|endoftext|>"] = {kEot};
}

ClipTokenizer::~ClipTokenizer() = default;

std::vector<int> ClipTokenizer::Impl::bpe(const std::string& piece) const {
  {
    std::lock_guard<std::mutex> lock(mu);
    const auto it = cache.find(piece);
    if (it != cache.end()) return it->second;
  }
  const auto& alpha = byte_alphabet();
  std::vector<std::string> word;
  for (unsigned char b : piece) word.push_back(alpha.symbol[b]);
  word.back() += "</w>";
  while (word.size() > 1) {
    int best = std::numeric_limits<int>::max();
    size_t best_i = 0;
    for (size_t i = 0; i + 1 < word.size(); ++i) {
      const auto it = ranks.find(word[i] + " " + word[i + 1]);
      if (it != ranks.end() && it->second < best) best = it->second, best_i = i;
    }
    if (best == std::numeric_limits<int>::max()) break;
    const std::string first = word[best_i], second = word[best_i + 1];
    std::vector<std::string> merged;
    merged.reserve(word.size());
    for (size_t i = 0; i < word.size();) {
      if (i + 1 < word.size() && word[i] == first && word[i + 1] == second) {
        merged.push_back(first + second);
        i += 2;
      } else {
        merged.push_back(word[i++]);
      }
    }
    word = std::move(merged);
  }
  std::vector<int> ids;
  ids.reserve(word.size());
  for (const auto& w : word) {
    const auto it = encoder.find(w);
    if (it == encoder.end())
      throw Error("CLIP BPE produced '" + w + "', which is not in the vocabulary");
    ids.push_back(it->second);
  }
  std::lock_guard<std::mutex> lock(mu);
  cache.emplace(piece, ids);
  return ids;
}

std::vector<int> ClipTokenizer::encode(const std::string& text) const {
  std::vector<int> ids;
  try {
    const U32 cleaned = clean_text32(text);
    for (const auto& [b, e] : pre_tokenize32(cleaned)) {
      const auto piece_ids = impl_->bpe(u32_to_utf8(cleaned.data() + b, e - b));
      ids.insert(ids.end(), piece_ids.begin(), piece_ids.end());
    }
  } catch (const Error& err) {
    rethrow_with_context("tokenizing '" + text.substr(0, 80) + "'", err);
  }
  return ids;
}

std::vector<int64_t> ClipTokenizer::tokenize(const std::string& text, int context_length,
                                             bool truncate) const {
  if (context_length < 2)
    throw Error("CLIP context length must be at least 2, got " + std::to_string(context_length));
  const std::vector<int> ids = encode(text);
  std::vector<int64_t> row(static_cast<size_t>(context_length), 0);
  const size_t n = ids.size() + 2;
  if (n > row.size() && !truncate)
    throw Error("input '" + text.substr(0, 80) + "' is too long for context length " +
                std::to_string(context_length) + " (" + std::to_string(n) + " tokens)");
  row[0] = kSot;
  const size_t n_copy = std::min(ids.size(), row.size() - 1);
  std::copy(ids.begin(), ids.begin() + static_cast<std::ptrdiff_t>(n_copy), row.begin() + 1);
  if (n > row.size())
    row.back() = kEot;
  else
    row[n - 1] = kEot;
  return row;
}

std::vector<int64_t> ClipTokenizer::tokenize(const std::vector<std::string>& texts,
                                             int context_length, bool truncate) const {
  std::vector<int64_t> out;
  out.reserve(texts.size() * static_cast<size_t>(std::max(context_length, 0)));
  for (const auto& t : texts) {
    const auto row = tokenize(t, context_length, truncate);
    out.insert(out.end(), row.begin(), row.end());
  }
  return out;
}

const std::string& ClipTokenizer::token_string(int id) const {
  if (id < 0 || id >= vocab_size())
    throw Error("CLIP token id " + std::to_string(id) + " is outside [0, " +
                std::to_string(vocab_size()) + ")");
  return impl_->vocab[static_cast<size_t>(id)];
}

std::string ClipTokenizer::decode(const std::vector<int>& ids) const {
  const auto& alpha = byte_alphabet();
  std::string bytes;
  for (int id : ids) {
    const U32 sym = utf8_to_u32(token_string(id));
    for (char32_t c : sym) {
      std::string one;
      append_utf8(one, c);
      const auto it = alpha.to_byte.find(one);
      bytes.push_back(it != alpha.to_byte.end() ? static_cast<char>(it->second) : '?');
    }
  }
  std::string out;
  for (size_t pos = 0;;) {
    const size_t w = bytes.find("</w>", pos);
    out.append(bytes, pos, w == std::string::npos ? std::string::npos : w - pos);
    if (w == std::string::npos) break;
    out.push_back(' ');
    pos = w + 4;
  }
  return out;
}

int ClipTokenizer::vocab_size() const { return static_cast<int>(impl_->vocab.size()); }

}  // namespace motion
