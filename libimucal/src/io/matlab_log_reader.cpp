// Matlab/Octave run logs (matlab_log_reader.hpp). A small evaluator of the
// statements such files hold: values are numeric matrices (row-major, each element
// with the line it came from, so every later refusal names a line), char rows and
// cell arrays. Sizes are bounded by the file's length, so no input can make it
// allocate without limit.

#include "matlab_log_reader.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

#include <imucal/time_base.hpp>

#include "column_map.hpp"
#include "matlab_arrays.hpp"
#include "run_log_text.hpp"

namespace imucal::detail {

namespace {

constexpr std::size_t kMaxDepth = 64;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Value {
  enum class Kind { matrix, text, cell };
  Kind kind = Kind::matrix;
  std::size_t rows = 0, cols = 0;  // matrix and cell
  std::vector<double> v;           // matrix, row-major
  std::vector<std::uint32_t> at;   // matrix: the line of each element
  std::string text;                // text: one char row
  std::vector<std::pair<std::size_t, std::uint32_t>> text_at;  // text: (offset, line) where each piece starts
  std::vector<Value> cell;         // cell, row-major
  bool cs_list = false;            // C{:}: spliced into the enclosing [] or {}
  std::size_t numel() const {
    return kind == Kind::text ? text.size() : kind == Kind::cell ? cell.size() : v.size();
  }
};

Value scalar(double x, std::size_t line) {
  Value r;
  r.rows = r.cols = 1;
  r.v = {x};
  r.at = {static_cast<std::uint32_t>(line)};
  return r;
}

enum class Tok {
  end, newline, ident, number, string, lparen, rparen, lbracket, rbracket, lbrace, rbrace,
  comma, semicolon, colon, assign, transpose, plus, minus, other
};

struct Token {
  Tok kind = Tok::end;
  std::string_view text;  // as written
  std::string str;        // a string's value
  double number = 0;
  std::size_t line = 0;
  bool space_before = false;
  bool space_after = false;  // a blank follows (for '-' and '+' inside [ ])
};

bool ident_start(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_'; }
bool ident_char(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

std::string shown(std::string_view s) {
  std::string out = "\"";
  for (char c : s.substr(0, 40)) out.push_back(static_cast<unsigned char>(c) < 0x20 ? '?' : c);
  if (s.size() > 40) out += "...";
  return out + "\"";
}

// Numbers as Octave writes them: 12, -0.5, .5, 1e-3, NaN, NA, Inf. `s` holds the
// whole token; false when it is not a number.
bool parse_number(std::string_view s, double& v) {
  if (s == "NaN" || s == "nan" || s == "NA") {
    v = kNaN;
    return true;
  }
  if (s == "Inf" || s == "inf") {
    v = std::numeric_limits<double>::infinity();
    return true;
  }
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec == std::errc::result_out_of_range && r.ptr == s.data() + s.size()) {
    v = std::numeric_limits<double>::infinity();  // Octave reads 1e999 as Inf; refused later
    return true;
  }
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && !s.empty() && s.front() != '-' && s.front() != '+';
}

class Lexer {
 public:
  explicit Lexer(std::string_view s) : s_(s) {}

  // `after_value`: the previous token ended a value, so a ' right after it is a transpose.
  Token next(bool after_value) {
    Token t;
    t.space_before = skip();
    t.line = line_;
    if (p_ >= s_.size()) return t;
    const char c = s_[p_];
    const std::size_t start = p_;
    const auto one = [&](Tok k) {
      ++p_;
      t.kind = k;
      t.text = s_.substr(start, 1);
      t.space_after = p_ < s_.size() && (s_[p_] == ' ' || s_[p_] == '\t');
      return t;
    };
    if (c == '\n') {
      ++line_;
      return one(Tok::newline);
    }
    if (ident_start(c)) {
      while (p_ < s_.size() && ident_char(s_[p_])) ++p_;
      t.kind = Tok::ident;
      t.text = s_.substr(start, p_ - start);
      return t;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) ||
        (c == '.' && p_ + 1 < s_.size() && std::isdigit(static_cast<unsigned char>(s_[p_ + 1])))) {
      while (p_ < s_.size() && (std::isdigit(static_cast<unsigned char>(s_[p_])) || s_[p_] == '.')) ++p_;
      if (p_ < s_.size() && (s_[p_] == 'e' || s_[p_] == 'E' || s_[p_] == 'd' || s_[p_] == 'D')) {
        std::size_t q = p_ + 1;
        if (q < s_.size() && (s_[q] == '+' || s_[q] == '-')) ++q;
        if (q < s_.size() && std::isdigit(static_cast<unsigned char>(s_[q]))) {
          p_ = q;
          while (p_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[p_]))) ++p_;
        }
      }
      t.text = s_.substr(start, p_ - start);
      std::string digits(t.text);
      for (char& d : digits)
        if (d == 'd' || d == 'D') d = 'e';  // Fortran-style exponent, which Matlab accepts
      t.kind = parse_number(digits, t.number) ? Tok::number : Tok::other;
      return t;
    }
    if (c == '\'' && after_value && !t.space_before) return one(Tok::transpose);
    if (c == '.' && p_ + 1 < s_.size() && s_[p_ + 1] == '\'' && after_value) {
      p_ += 2;
      t.kind = Tok::transpose;
      t.text = s_.substr(start, 2);
      return t;
    }
    if (c == '\'' || c == '"') {
      ++p_;
      for (;;) {
        if (p_ >= s_.size() || s_[p_] == '\n') {  // unterminated
          t.kind = Tok::other;
          t.text = s_.substr(start, p_ - start);
          return t;
        }
        if (s_[p_] == c) {
          if (p_ + 1 < s_.size() && s_[p_ + 1] == c) {
            t.str.push_back(c);
            p_ += 2;
            continue;
          }
          ++p_;
          break;
        }
        t.str.push_back(s_[p_++]);
      }
      t.kind = Tok::string;
      t.text = s_.substr(start, p_ - start);
      return t;
    }
    switch (c) {
      case '(': return one(Tok::lparen);
      case ')': return one(Tok::rparen);
      case '[': return one(Tok::lbracket);
      case ']': return one(Tok::rbracket);
      case '{': return one(Tok::lbrace);
      case '}': return one(Tok::rbrace);
      case ',': return one(Tok::comma);
      case ';': return one(Tok::semicolon);
      case ':': return one(Tok::colon);
      case '+': return one(Tok::plus);
      case '-': return one(Tok::minus);
      case '=':
        if (p_ + 1 < s_.size() && s_[p_ + 1] == '=') break;
        return one(Tok::assign);
      default: break;
    }
    return one(Tok::other);
  }

 private:
  // Blanks, comments (to the line end, which stays), `...` continuations (the
  // rest of the line and its end) and %{ … %} blocks. True when anything was skipped.
  bool skip() {
    bool any = false;
    while (p_ < s_.size()) {
      const char c = s_[p_];
      if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++p_;
        any = true;
      } else if (c == '.' && s_.substr(p_, 3) == "...") {
        while (p_ < s_.size() && s_[p_] != '\n') ++p_;
        if (p_ < s_.size()) {
          ++p_;
          ++line_;
        }
        any = true;
      } else if (c == '%' || c == '#') {
        if (block_start()) {
          skip_block();
        } else {
          while (p_ < s_.size() && s_[p_] != '\n') ++p_;
        }
        any = true;
      } else {
        break;
      }
    }
    return any;
  }
  static bool blank_to_eol(std::string_view rest) {
    for (char c : rest) {
      if (c == '\n') return true;
      if (c != ' ' && c != '\t' && c != '\r') return false;
    }
    return true;
  }
  bool line_blank_before() const {
    for (std::size_t i = p_; i-- > 0;) {
      if (s_[i] == '\n') return true;
      if (s_[i] != ' ' && s_[i] != '\t') return false;
    }
    return true;
  }
  bool block_start() const {
    return p_ + 1 < s_.size() && s_[p_ + 1] == '{' && line_blank_before() && blank_to_eol(s_.substr(p_ + 2));
  }
  void skip_block() {
    // Up to a line holding only %} (or #}); an unclosed block runs to the end.
    while (p_ < s_.size()) {
      while (p_ < s_.size() && s_[p_] != '\n') ++p_;
      if (p_ >= s_.size()) return;
      ++p_;
      ++line_;
      std::size_t q = p_;
      while (q < s_.size() && (s_[q] == ' ' || s_[q] == '\t')) ++q;
      if (q + 1 < s_.size() && (s_[q] == '%' || s_[q] == '#') && s_[q + 1] == '}' && blank_to_eol(s_.substr(q + 2))) {
        p_ = q + 2;
        while (p_ < s_.size() && s_[p_] != '\n') ++p_;
        return;
      }
    }
  }

  std::string_view s_;
  std::size_t p_ = 0;
  std::size_t line_ = 1;
};

struct Arg {
  bool colon = false;
  Value value;
};

class Evaluator {
 public:
  Evaluator(std::string_view text, std::string_view name)
      : lex_(text), name_(name), limit_(8 * text.size() + 1024), budget_(16 * text.size() + 4096) {}

  Result<void> run();

  struct Var {
    Value value;
    std::size_t line = 0;   // of its (last) definition
    std::size_t order = 0;  // first definition, for messages
  };
  std::map<std::string, Var, std::less<>> vars;

 private:
  std::unexpected<Error> error(std::size_t line, std::string message) const {
    return fail(Errc::parse_error, std::move(message), std::string(name_), line);
  }
  std::unexpected<Error> unexpected(const Token& t, std::string_view expected) const {
    std::string got = t.kind == Tok::end       ? "the end of the file"
                      : t.kind == Tok::newline ? "the line end"
                                               : shown(t.text);
    return error(t.line, "expected " + std::string(expected) + ", got " + got);
  }
  const Token& peek() {
    if (!have_) {
      tok_ = lex_.next(after_value_);
      have_ = true;
    }
    return tok_;
  }
  Token take() {
    peek();
    have_ = false;
    after_value_ = tok_.kind == Tok::ident || tok_.kind == Tok::number || tok_.kind == Tok::rparen ||
                   tok_.kind == Tok::rbracket || tok_.kind == Tok::rbrace || tok_.kind == Tok::transpose ||
                   tok_.kind == Tok::string;
    return std::move(tok_);
  }
  Result<void> check_size(std::size_t n, std::size_t line) const {
    if (n > limit_) return error(line, "array of " + std::to_string(n) + " elements is larger than this file can hold");
    return {};
  }

  Result<void> statement();
  Result<void> command(const Token& word);
  Result<void> assign(const Token& name);
  Result<void> indexed_assign(const Token& name, std::vector<Arg> args, std::size_t line);
  Result<void> store(const std::string& name, Value v, std::size_t line);
  Result<void> end_of_statement();
  Result<Value> expr(std::size_t depth);
  Result<Value> primary(std::size_t depth);
  Result<Value> literal(Tok close, std::size_t open_line, std::size_t depth);
  Result<std::vector<Arg>> args(std::size_t depth);
  Result<Value> call(const Token& name, std::vector<Arg> a);
  Result<Value> index(const Value& v, const std::vector<Arg>& a, std::size_t line);
  Result<Value> hcat(std::vector<Value> items, std::size_t line);
  Result<Value> vcat(std::vector<Value> rows, std::size_t line);
  Result<Value> sscanf(const Value& text, const Value& format, std::size_t line);

  Lexer lex_;
  std::string name_;
  Token tok_;
  bool have_ = false;
  bool after_value_ = false;
  std::size_t limit_;   // elements of one value
  std::size_t budget_;  // elements of all variables
  std::size_t used_ = 0;
  std::size_t defined_ = 0;
};

// Elements a value holds, a cell's texts included (the size limits count these).
std::size_t weight(const Value& v) {
  if (v.kind != Value::Kind::cell) return v.numel();
  std::size_t w = v.cell.size();
  for (const auto& e : v.cell) w += weight(e);
  return w;
}

Value transpose(const Value& a) {
  Value r;
  r.kind = a.kind;
  r.rows = a.cols;
  r.cols = a.rows;
  if (a.kind == Value::Kind::cell) {
    r.cell.resize(a.cell.size());
    for (std::size_t i = 0; i < a.rows; ++i)
      for (std::size_t j = 0; j < a.cols; ++j) r.cell[j * a.rows + i] = a.cell[i * a.cols + j];
    return r;
  }
  r.v.resize(a.v.size());
  r.at.resize(a.at.size());
  for (std::size_t i = 0; i < a.rows; ++i)
    for (std::size_t j = 0; j < a.cols; ++j) {
      r.v[j * a.rows + i] = a.v[i * a.cols + j];
      r.at[j * a.rows + i] = a.at[i * a.cols + j];
    }
  return r;
}

Result<void> Evaluator::run() {
  for (;;) {
    const Token& t = peek();
    if (t.kind == Tok::end) return {};
    if (t.kind == Tok::newline || t.kind == Tok::semicolon || t.kind == Tok::comma) {
      take();
      continue;
    }
    if (auto r = statement(); !r) return r;
  }
}

Result<void> Evaluator::end_of_statement() {
  const Token& t = peek();
  if (t.kind == Tok::end) return {};
  if (t.kind == Tok::newline || t.kind == Tok::semicolon || t.kind == Tok::comma) {
    take();
    return {};
  }
  return unexpected(t, "';' or a line end after the statement");
}

Result<void> Evaluator::statement() {
  if (peek().kind != Tok::ident) {
    // A bare value (`1;` opens Octave script files): evaluated and dropped.
    auto v = expr(0);
    if (!v) return std::unexpected(v.error());
    return end_of_statement();
  }
  Token name = take();
  static constexpr std::string_view kCommands[] = {"clear", "clc", "close", "format", "more", "clearvars", "warning"};
  const bool is_command = std::find(std::begin(kCommands), std::end(kCommands), name.text) != std::end(kCommands);
  if (peek().kind == Tok::assign) {
    take();
    return assign(name);
  }
  if (is_command && peek().kind != Tok::lparen) return command(name);
  if (peek().kind == Tok::lparen) {
    const std::size_t line = peek().line;
    take();
    auto a = args(0);
    if (!a) return std::unexpected(a.error());
    if (peek().kind == Tok::assign) {
      take();
      return indexed_assign(name, std::move(*a), line);
    }
    // An expression statement such as t(3) or ones(2): evaluated and dropped; a call
    // this reader does not know (disp, plot) is refused.
    auto it = vars.find(name.text);
    auto v = it != vars.end() ? index(it->second.value, *a, line) : call(name, std::move(*a));
    if (!v) return std::unexpected(v.error());
    return end_of_statement();
  }
  if (vars.find(name.text) == vars.end())
    return error(name.line, "unknown name " + shown(name.text) + " (expected an assignment NAME = …)");
  return end_of_statement();
}

Result<void> Evaluator::command(const Token& word) {
  std::vector<std::string> names;
  while (peek().kind == Tok::ident || peek().kind == Tok::minus) {
    Token t = take();
    if (t.kind == Tok::ident) names.emplace_back(t.text);
  }
  if (word.text == "clear" || word.text == "clearvars") {
    const bool all = names.empty() || std::find(names.begin(), names.end(), "all") != names.end() ||
                     std::find(names.begin(), names.end(), "variables") != names.end();
    for (auto it = vars.begin(); it != vars.end();) {
      if (all || std::find(names.begin(), names.end(), it->first) != names.end()) {
        used_ -= weight(it->second.value);
        it = vars.erase(it);
      } else {
        ++it;
      }
    }
  }
  return end_of_statement();
}

Result<void> Evaluator::store(const std::string& name, Value v, std::size_t line) {
  if (v.cs_list) return error(line, "a cell list C{:} can only be used inside [ ] or { }");
  auto it = vars.find(name);
  const std::size_t old = it == vars.end() ? 0 : weight(it->second.value), now = weight(v);
  if (used_ - old + now > budget_) return error(line, "the arrays hold more elements than this file can hold");
  used_ = used_ - old + now;
  if (it == vars.end()) it = vars.emplace(name, Var{{}, line, defined_++}).first;
  it->second.value = std::move(v);
  it->second.line = line;
  return {};
}

Result<void> Evaluator::assign(const Token& name) {
  auto v = expr(0);
  if (!v) return std::unexpected(v.error());
  if (auto r = store(std::string(name.text), std::move(*v), name.line); !r) return r;
  return end_of_statement();
}

// NAME(i) = x, NAME(i,j) = x, NAME(i,:) = row, NAME(:,j) = column: the way a logger
// appends one sample per statement. Missing elements are 0, as in Octave.
Result<void> Evaluator::indexed_assign(const Token& name, std::vector<Arg> a, std::size_t line) {
  auto rhs = expr(0);
  if (!rhs) return std::unexpected(rhs.error());
  if (rhs->kind != Value::Kind::matrix) return error(line, "only numbers can be assigned to " + std::string(name.text) + "(…)");
  // In place: a logger's file appends one sample per statement, so no copies.
  auto it = vars.find(name.text);
  if (it == vars.end()) it = vars.emplace(std::string(name.text), Var{{}, name.line, defined_++}).first;
  Value& cur = it->second.value;
  it->second.line = name.line;
  if (cur.kind != Value::Kind::matrix) return error(line, std::string(name.text) + " is not a numeric array");
  const std::size_t before = cur.v.size();
  const auto index_of = [&](const Arg& g, std::size_t& out) -> Result<void> {
    if (g.colon) return error(line, "expected an index, got ':'");
    if (g.value.kind != Value::Kind::matrix || g.value.v.size() != 1 || !(g.value.v[0] >= 1) ||
        g.value.v[0] != std::floor(g.value.v[0]) || g.value.v[0] > static_cast<double>(limit_))
      return error(line, "expected a positive whole index in " + std::string(name.text) + "(…)");
    out = static_cast<std::size_t>(g.value.v[0]);
    return {};
  };
  std::size_t r0 = 0, c0 = 0, nr = 1, nc = 1;  // the block written, 0-based start
  if (a.size() == 1) {
    std::size_t k = 0;
    if (auto e = index_of(a[0], k); !e) return e;
    const bool column = cur.cols == 1 && cur.rows > 1;
    if (cur.rows > 1 && cur.cols > 1) {
      if (k > cur.v.size()) return error(line, "linear index beyond a matrix's end in " + std::string(name.text) + "(…)");
      r0 = (k - 1) % cur.rows;
      c0 = (k - 1) / cur.rows;
    } else if (column) {
      r0 = k - 1;
    } else {
      c0 = k - 1;
    }
  } else if (a.size() == 2) {
    if (a[0].colon && a[1].colon) return error(line, "expected an index in " + std::string(name.text) + "(:,:) = …");
    if (a[0].colon) {
      nr = rhs->v.size();
      if (auto e = index_of(a[1], c0); !e) return e;
      --c0;
    } else if (a[1].colon) {
      nc = rhs->v.size();
      if (auto e = index_of(a[0], r0); !e) return e;
      --r0;
    } else {
      if (auto e = index_of(a[0], r0); !e) return e;
      if (auto e = index_of(a[1], c0); !e) return e;
      --r0;
      --c0;
    }
  } else {
    return error(line, "expected one or two indices in " + std::string(name.text) + "(…) = …");
  }
  if (rhs->v.size() != nr * nc)
    return error(line, std::to_string(rhs->v.size()) + " values for " + std::to_string(nr * nc) + " places in " +
                           std::string(name.text) + "(…)");
  const std::size_t rows = std::max(cur.rows, r0 + nr), cols = std::max(cur.cols, c0 + nc);
  if (rows > limit_ || cols > limit_ || rows * cols > limit_ || used_ - before + rows * cols > budget_)
    return error(line, std::string(name.text) + " would be larger than this file can hold");
  if (cols != cur.cols || rows != cur.rows) {
    if (cols == cur.cols || cur.v.empty()) {  // new rows (or a fresh array): appended in place
      cur.v.resize(rows * cols, 0.0);
      cur.at.resize(rows * cols, static_cast<std::uint32_t>(line));
    } else {
      Value g;
      g.rows = rows;
      g.cols = cols;
      g.v.assign(rows * cols, 0.0);
      g.at.assign(rows * cols, static_cast<std::uint32_t>(line));
      for (std::size_t i = 0; i < cur.rows; ++i)
        for (std::size_t j = 0; j < cur.cols; ++j) {
          g.v[i * cols + j] = cur.v[i * cur.cols + j];
          g.at[i * cols + j] = cur.at[i * cur.cols + j];
        }
      cur = std::move(g);
    }
    cur.rows = rows;
    cur.cols = cols;
  }
  for (std::size_t i = 0; i < nr; ++i)
    for (std::size_t j = 0; j < nc; ++j) {
      cur.v[(r0 + i) * cols + c0 + j] = rhs->v[i * nc + j];
      cur.at[(r0 + i) * cols + c0 + j] = rhs->at[i * nc + j];
    }
  used_ = used_ - before + cur.v.size();
  return end_of_statement();
}

Result<Value> Evaluator::expr(std::size_t depth) {
  if (depth > kMaxDepth) return error(peek().line, "nested too deeply");
  // Unary signs only: these files hold values, not arithmetic.
  if (peek().kind == Tok::minus || peek().kind == Tok::plus) {
    const Token sign = take();
    auto v = expr(depth + 1);
    if (!v) return v;
    if (v->kind != Value::Kind::matrix) return error(sign.line, "a sign before text");
    if (sign.kind == Tok::minus)
      for (double& x : v->v) x = -x;
    return v;
  }
  auto v = primary(depth + 1);
  if (!v) return v;
  for (;;) {
    const Token& t = peek();
    if (t.kind == Tok::transpose) {
      const Token tr = take();
      if (v->kind == Value::Kind::text) return error(tr.line, "a transposed text is not a row of a run log");
      v = transpose(*v);
    } else if (t.kind == Tok::lparen && !t.space_before) {
      const std::size_t line = t.line;
      take();
      auto a = args(depth + 1);
      if (!a) return std::unexpected(a.error());
      v = index(*v, *a, line);
      if (!v) return v;
    } else if (t.kind == Tok::lbrace && !t.space_before && v->kind == Value::Kind::cell) {
      const Token open = take();
      if (peek().kind != Tok::colon) return unexpected(peek(), "':' in C{:}");
      take();
      if (peek().kind != Tok::rbrace) return unexpected(peek(), "'}' closing C{:");
      take();
      v->cs_list = true;
    } else {
      break;
    }
  }
  const Token& t = peek();
  if (t.kind == Tok::other && (t.text == "*" || t.text == "/" || t.text == "^" || t.text == "." || t.text == "="))
    return error(t.line, "arithmetic (" + shown(t.text) + ") is not supported: these files hold values");
  return v;
}

Result<Value> Evaluator::primary(std::size_t depth) {
  Token t = take();
  switch (t.kind) {
    case Tok::number:
      return scalar(t.number, t.line);
    case Tok::string: {
      Value s;
      s.kind = Value::Kind::text;
      s.text = std::move(t.str);
      s.text_at = {{0, static_cast<std::uint32_t>(t.line)}};
      s.rows = 1;
      s.cols = s.text.size();
      return s;
    }
    case Tok::lbracket:
      return literal(Tok::rbracket, t.line, depth + 1);
    case Tok::lbrace:
      return literal(Tok::rbrace, t.line, depth + 1);
    case Tok::lparen: {
      auto v = expr(depth + 1);
      if (!v) return v;
      if (peek().kind != Tok::rparen) return unexpected(peek(), "')'");
      take();
      return v;
    }
    case Tok::ident: {
      double x = 0;
      if (auto it = vars.find(t.text); it != vars.end()) {
        if (peek().kind == Tok::lparen && !peek().space_before) {  // a slice: no copy of the whole array
          const std::size_t line = peek().line;
          take();
          auto a = args(depth + 1);
          if (!a) return std::unexpected(a.error());
          return index(it->second.value, *a, line);
        }
        return it->second.value;
      }
      if (peek().kind == Tok::lparen && !peek().space_before) {
        take();
        auto a = args(depth + 1);
        if (!a) return std::unexpected(a.error());
        return call(t, std::move(*a));
      }
      if (parse_number(t.text, x)) return scalar(x, t.line);
      std::vector<Arg> none;
      return call(t, std::move(none));
    }
    default:
      return unexpected(t, "a number, an array or a name");
  }
}

// [ … ] or { … }: elements separated by blanks or ',', rows by ';' or line ends.
Result<Value> Evaluator::literal(Tok close, std::size_t open_line, std::size_t depth) {
  if (depth > kMaxDepth) return error(open_line, "nested too deeply");
  const bool is_cell = close == Tok::rbrace;
  std::vector<std::vector<Value>> rows(1);
  std::size_t elements = 0;
  bool after_separator = true;
  for (;;) {
    const Token& t = peek();
    if (t.kind == close) {
      take();
      break;
    }
    if (t.kind == Tok::end || t.kind == Tok::rbracket || t.kind == Tok::rbrace || t.kind == Tok::rparen)
      return error(t.line, std::string("expected '") + (is_cell ? "}" : "]") + "' to close the " +
                               (is_cell ? "cell array" : "matrix") + " opened on line " + std::to_string(open_line) +
                               ", got " + (t.kind == Tok::end ? std::string("the end of the file") : shown(t.text)));
    if (t.kind == Tok::semicolon || t.kind == Tok::newline) {
      take();
      if (!rows.back().empty()) rows.emplace_back();
      after_separator = true;
      continue;
    }
    if (t.kind == Tok::comma) {
      take();
      after_separator = true;
      continue;
    }
    // As Octave reads [a -b] (two elements) but [a - b] and [a-b] (one difference):
    // the latter are arithmetic, which these files do not hold.
    if ((t.kind == Tok::minus || t.kind == Tok::plus) && !after_separator && (!t.space_before || t.space_after))
      return error(t.line, "arithmetic (" + shown(t.text) + ") is not supported: these files hold values");
    auto v = expr(depth + 1);
    if (!v) return v;
    after_separator = false;
    elements += weight(*v);
    if (elements > limit_) return error(open_line, "array larger than this file can hold");
    if (v->cs_list) {
      for (auto& e : v->cell) rows.back().push_back(std::move(e));
    } else if (is_cell && v->kind != Value::Kind::cell) {
      Value c;
      c.kind = Value::Kind::cell;
      c.rows = c.cols = 1;
      c.cell.push_back(std::move(*v));
      rows.back().push_back(std::move(c));
    } else {
      rows.back().push_back(std::move(*v));
    }
  }
  if (rows.back().empty()) rows.pop_back();
  std::vector<Value> stacked;
  for (auto& r : rows) {
    auto h = hcat(std::move(r), open_line);
    if (!h) return h;
    stacked.push_back(std::move(*h));
  }
  auto out = vcat(std::move(stacked), open_line);
  if (out && is_cell && out->kind != Value::Kind::cell) {  // {} → an empty cell
    out->kind = Value::Kind::cell;
  }
  return out;
}

Result<Value> Evaluator::hcat(std::vector<Value> items, std::size_t line) {
  std::erase_if(items, [](const Value& v) { return v.kind == Value::Kind::matrix && v.v.empty(); });
  if (items.empty()) return Value{};
  if (items.size() == 1) return std::move(items[0]);
  const Value::Kind kind = items[0].kind;
  for (const auto& v : items)
    if (v.kind != kind) return error(line, "text and numbers in one array");
  Value r;
  r.kind = kind;
  if (kind == Value::Kind::text) {
    for (auto& v : items) {
      for (const auto& [off, l] : v.text_at) r.text_at.emplace_back(r.text.size() + off, l);
      r.text += v.text;
    }
    r.rows = 1;
    r.cols = r.text.size();
    return r;
  }
  r.rows = items[0].rows;
  for (const auto& v : items) {
    if (v.rows != r.rows)
      return error(line, "cannot put arrays of " + std::to_string(r.rows) + " and " + std::to_string(v.rows) +
                             " rows side by side");
    r.cols += v.cols;
  }
  if (auto c = check_size(r.rows * r.cols, line); !c) return std::unexpected(c.error());
  if (kind == Value::Kind::cell) {
    r.cell.reserve(r.rows * r.cols);
    for (std::size_t i = 0; i < r.rows; ++i)
      for (auto& v : items)
        for (std::size_t j = 0; j < v.cols; ++j) r.cell.push_back(std::move(v.cell[i * v.cols + j]));
    return r;
  }
  r.v.reserve(r.rows * r.cols);
  r.at.reserve(r.rows * r.cols);
  for (std::size_t i = 0; i < r.rows; ++i)
    for (const auto& v : items) {
      r.v.insert(r.v.end(), v.v.begin() + static_cast<std::ptrdiff_t>(i * v.cols),
                 v.v.begin() + static_cast<std::ptrdiff_t>((i + 1) * v.cols));
      r.at.insert(r.at.end(), v.at.begin() + static_cast<std::ptrdiff_t>(i * v.cols),
                  v.at.begin() + static_cast<std::ptrdiff_t>((i + 1) * v.cols));
    }
  return r;
}

Result<Value> Evaluator::vcat(std::vector<Value> rows, std::size_t line) {
  std::erase_if(rows, [](const Value& v) { return v.kind == Value::Kind::matrix && v.v.empty(); });
  if (rows.empty()) return Value{};
  if (rows.size() == 1) return std::move(rows[0]);
  const Value::Kind kind = rows[0].kind;
  Value r;
  r.kind = kind;
  r.cols = rows[0].cols;
  for (const auto& v : rows) {
    if (v.kind != kind) return error(line, "text and numbers in one array");
    if (kind == Value::Kind::text) return error(line, "rows of text of a char matrix (use a cell array { })");
    if (v.cols != r.cols)
      return error(v.kind == Value::Kind::matrix && !v.at.empty() ? v.at[0] : line,
                   "a row of " + std::to_string(v.cols) + " values under rows of " + std::to_string(r.cols) +
                       " (every row of a matrix has as many values)");
    r.rows += v.rows;
  }
  if (auto c = check_size(r.rows * r.cols, line); !c) return std::unexpected(c.error());
  for (auto& v : rows) {
    if (kind == Value::Kind::cell) {
      for (auto& e : v.cell) r.cell.push_back(std::move(e));
    } else {
      r.v.insert(r.v.end(), v.v.begin(), v.v.end());
      r.at.insert(r.at.end(), v.at.begin(), v.at.end());
    }
  }
  return r;
}

Result<std::vector<Arg>> Evaluator::args(std::size_t depth) {
  std::vector<Arg> out;
  if (peek().kind == Tok::rparen) {
    take();
    return out;
  }
  for (;;) {
    Arg a;
    if (peek().kind == Tok::colon) {
      take();
      a.colon = true;
    } else {
      auto v = expr(depth + 1);
      if (!v) return std::unexpected(v.error());
      a.value = std::move(*v);
    }
    out.push_back(std::move(a));
    const Token t = take();
    if (t.kind == Tok::rparen) return out;
    if (t.kind != Tok::comma) return unexpected(t, "',' or ')' in the argument list");
  }
}

// The 1-based positions an index selects along a dimension of `n`.
Result<std::vector<std::size_t>> picks(const Arg& a, std::size_t n, std::size_t line, const std::string& file) {
  std::vector<std::size_t> out;
  if (a.colon) {
    out.resize(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = i;
    return out;
  }
  if (a.value.kind != Value::Kind::matrix) return fail(Errc::parse_error, "an index must be a number", file, line);
  for (double x : a.value.v) {
    if (!(x >= 1) || x != std::floor(x) || x > static_cast<double>(n))
      return fail(Errc::parse_error,
                  "index " + std::to_string(x) + " outside 1.." + std::to_string(n), file, line);
    out.push_back(static_cast<std::size_t>(x) - 1);
  }
  return out;
}

Result<Value> Evaluator::index(const Value& v, const std::vector<Arg>& a, std::size_t line) {
  if (v.kind != Value::Kind::matrix) return error(line, "only numeric arrays can be indexed with ( )");
  Value r;
  if (a.size() == 1) {  // linear, column-major
    auto k = picks(a[0], v.v.size(), line, name_);
    if (!k) return std::unexpected(k.error());
    r.rows = k->size();
    r.cols = 1;
    if (!a[0].colon && v.rows == 1) std::swap(r.rows, r.cols);
    for (std::size_t i : *k) {
      const std::size_t row = v.rows ? i % v.rows : 0, col = v.rows ? i / v.rows : 0;
      r.v.push_back(v.v[row * v.cols + col]);
      r.at.push_back(v.at[row * v.cols + col]);
    }
    return r;
  }
  if (a.size() != 2) return error(line, "expected one or two indices");
  auto ri = picks(a[0], v.rows, line, name_);
  if (!ri) return std::unexpected(ri.error());
  auto ci = picks(a[1], v.cols, line, name_);
  if (!ci) return std::unexpected(ci.error());
  r.rows = ri->size();
  r.cols = ci->size();
  if (auto c = check_size(r.rows * r.cols, line); !c) return std::unexpected(c.error());
  r.v.reserve(r.rows * r.cols);
  r.at.reserve(r.rows * r.cols);
  for (std::size_t i : *ri)
    for (std::size_t j : *ci) {
      r.v.push_back(v.v[i * v.cols + j]);
      r.at.push_back(v.at[i * v.cols + j]);
    }
  return r;
}

Result<Value> Evaluator::sscanf(const Value& text, const Value& format, std::size_t line) {
  if (text.kind != Value::Kind::text || format.kind != Value::Kind::text)
    return error(line, "sscanf: expected text and a format");
  const std::string& f = format.text;
  if (f != "%f" && f != "%g" && f != "%e" && f != "%lf" && f != "%d")
    return error(line, "sscanf: only the format '%f' is supported, got " + shown(f));
  Value r;
  std::size_t piece = 0;
  const std::string_view s = text.text;
  std::size_t p = 0;
  const auto line_at = [&](std::size_t off) {
    while (piece + 1 < text.text_at.size() && text.text_at[piece + 1].first <= off) ++piece;
    return text.text_at.empty() ? static_cast<std::uint32_t>(line) : text.text_at[piece].second;
  };
  while (p < s.size()) {
    while (p < s.size() && (s[p] == ' ' || s[p] == '\t' || s[p] == '\n' || s[p] == '\r' || s[p] == ',')) ++p;
    if (p >= s.size()) break;
    std::size_t q = p;
    while (q < s.size() && s[q] != ' ' && s[q] != '\t' && s[q] != '\n' && s[q] != '\r' && s[q] != ',') ++q;
    std::string_view word = s.substr(p, q - p);
    double x = 0;
    bool neg = false;
    if (word.size() > 1 && (word.front() == '-' || word.front() == '+')) {
      neg = word.front() == '-';
      word.remove_prefix(1);
    }
    if (!parse_number(word, x)) return error(line_at(p), "expected a number, got " + shown(s.substr(p, q - p)));
    r.v.push_back(neg ? -x : x);
    r.at.push_back(line_at(p));
    p = q;
  }
  r.rows = r.v.size();
  r.cols = r.v.empty() ? 0 : 1;
  return r;
}

Result<Value> Evaluator::call(const Token& name, std::vector<Arg> a) {
  const std::string_view f = name.text;
  const std::size_t line = name.line;
  for (const auto& x : a)
    if (x.colon) return error(line, "':' is not an argument of " + std::string(f) + "()");
  const auto whole = [&](const Value& v, std::size_t& n) -> Result<void> {
    if (v.kind != Value::Kind::matrix || v.v.size() != 1 || !(v.v[0] >= 0) || v.v[0] != std::floor(v.v[0]) ||
        v.v[0] > static_cast<double>(limit_))
      return error(line, std::string(f) + "(): expected whole sizes");
    n = static_cast<std::size_t>(v.v[0]);
    return {};
  };
  if (f == "NaN" || f == "nan" || f == "NA" || f == "zeros" || f == "ones" || f == "Inf" || f == "inf") {
    std::size_t r = 1, c = 1;
    if (a.size() > 2) return error(line, std::string(f) + "(): expected at most 2 sizes");
    if (!a.empty())
      if (auto e = whole(a[0].value, r); !e) return std::unexpected(e.error());
    c = r;
    if (a.size() == 2)
      if (auto e = whole(a[1].value, c); !e) return std::unexpected(e.error());
    if (a.empty()) r = c = 1;
    if (r > limit_ || c > limit_ || r * c > limit_) return error(line, std::string(f) + "(): larger than this file can hold");
    const double fill = f == "zeros" ? 0.0 : f == "ones" ? 1.0 : (f == "Inf" || f == "inf")
                                                                   ? std::numeric_limits<double>::infinity()
                                                                   : kNaN;
    Value v;
    v.rows = r;
    v.cols = c;
    v.v.assign(r * c, fill);
    v.at.assign(r * c, static_cast<std::uint32_t>(line));
    return v;
  }
  if (f == "reshape") {
    if (a.size() != 3) return error(line, "reshape(): expected reshape(X, ROWS, COLS)");
    const Value& x = a[0].value;
    if (x.kind != Value::Kind::matrix) return error(line, "reshape(): expected a numeric array");
    const bool free_r = a[1].value.kind == Value::Kind::matrix && a[1].value.v.empty();
    const bool free_c = a[2].value.kind == Value::Kind::matrix && a[2].value.v.empty();
    std::size_t r = 0, c = 0;
    if (!free_r)
      if (auto e = whole(a[1].value, r); !e) return std::unexpected(e.error());
    if (!free_c)
      if (auto e = whole(a[2].value, c); !e) return std::unexpected(e.error());
    const std::size_t n = x.v.size();
    if (free_r && free_c) return error(line, "reshape(): only one size may be []");
    if (free_r) r = c ? n / c : 0;
    if (free_c) c = r ? n / r : 0;
    if (r * c != n) {
      // One row per line (as write_matlab writes them): name the line that is off.
      const std::size_t width = free_c ? r : c;
      std::size_t count = 0;
      for (std::size_t i = 0; i < n; ++i) {
        ++count;
        if (i + 1 == n || x.at[i + 1] != x.at[i]) {
          if (count != width)
            return error(x.at[i], "expected " + std::to_string(width) + " numbers in this row, got " +
                                      std::to_string(count));
          count = 0;
        }
      }
      return error(line, "reshape(): " + std::to_string(n) + " values do not fill a " +
                             (free_r ? std::string("[]") : std::to_string(r)) + "x" +
                             (free_c ? std::string("[]") : std::to_string(c)) + " array");
    }
    // Column-major in, column-major out.
    Value v;
    v.rows = r;
    v.cols = c;
    v.v.resize(n);
    v.at.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t si = x.rows ? k % x.rows : 0, sj = x.rows ? k / x.rows : 0;
      const std::size_t di = k % r, dj = k / r;
      v.v[di * c + dj] = x.v[si * x.cols + sj];
      v.at[di * c + dj] = x.at[si * x.cols + sj];
    }
    return v;
  }
  if (f == "sscanf") {
    if (a.size() != 2) return error(line, "sscanf(): expected sscanf(TEXT, '%f')");
    return sscanf(a[0].value, a[1].value, line);
  }
  if (f == "double" && a.size() == 1 && a[0].value.kind == Value::Kind::matrix) return std::move(a[0].value);
  return error(line, "unknown function or array " + shown(f) +
                         " (this reader evaluates numeric arrays: [ ], NaN, zeros, reshape, sscanf)");
}

}  // namespace

bool looks_like_matlab(std::string_view text) {
  if (text.starts_with("\xEF\xBB\xBF")) text.remove_prefix(3);
  std::size_t p = 0;
  while (p < text.size()) {
    std::size_t e = text.find('\n', p);
    if (e == std::string_view::npos) e = text.size();
    std::string_view l = text.substr(p, e - p);
    p = e + 1;
    while (!l.empty() && (l.front() == ' ' || l.front() == '\t' || l.front() == '\r')) l.remove_prefix(1);
    if (l.empty()) continue;
    if (l.front() == '%') return true;  // a CSV log's comments start with '#'
    // A CSV log that declares its format is one, whatever its column names look like.
    if (l.starts_with("# format: gimbal-log")) return false;
    if (l.front() == '#') continue;
    if (!ident_start(l.front())) return false;
    std::size_t i = 0;
    while (i < l.size() && ident_char(l[i])) ++i;
    while (i < l.size() && (l[i] == ' ' || l[i] == '\t')) ++i;
    if (i < l.size() && l[i] == '(') {
      const auto close = l.find(')', i);
      if (close == std::string_view::npos) return false;
      i = close + 1;
      while (i < l.size() && (l[i] == ' ' || l[i] == '\t')) ++i;
    }
    return i < l.size() && l[i] == '=' && (i + 1 >= l.size() || l[i + 1] != '=');
  }
  return false;
}

Result<RunLog> parse_matlab_log(std::string_view text, std::string_view name, const ReadLogOptions& options,
                                ReadLogReport* report) {
  if (text.starts_with("\xEF\xBB\xBF")) text.remove_prefix(3);
  const std::string file(name);
  const auto error = [&](std::size_t line, std::string message) {
    return fail(Errc::parse_error, std::move(message), file, line);
  };
  if (report) report->matlab = true;

  RunLog log;
  // Metadata: the `% key: value` comments before the first statement.
  std::size_t lines = 0;
  {
    std::size_t p = 0;
    while (p < text.size()) {
      std::size_t e = text.find('\n', p);
      if (e == std::string_view::npos) e = text.size();
      std::string_view l = text.substr(p, e - p);
      p = e + 1;
      while (!l.empty() && (l.front() == ' ' || l.front() == '\t')) l.remove_prefix(1);
      while (!l.empty() && (l.back() == '\r' || l.back() == ' ' || l.back() == '\t')) l.remove_suffix(1);
      if (l.empty()) continue;
      if (l.front() != '%' && l.front() != '#') break;
      l.remove_prefix(1);
      const auto colon = l.find(':');
      if (colon == std::string_view::npos) continue;
      std::string_view key = l.substr(0, colon), value = l.substr(colon + 1);
      while (!key.empty() && key.front() == ' ') key.remove_prefix(1);
      while (!key.empty() && key.back() == ' ') key.remove_suffix(1);
      while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
      if (key.empty() || key.find_first_of(" \t\r") != std::string_view::npos ||
          value.find('\r') != std::string_view::npos)
        continue;
      log.metadata.emplace_back(std::string(key), std::string(value));
    }
    lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1;
  }

  Evaluator ev(text, name);
  if (auto r = ev.run(); !r) return std::unexpected(r.error());

  // Arrays in definition order, for messages and for unknown columns.
  std::vector<const std::pair<const std::string, Evaluator::Var>*> defined;
  for (const auto& kv : ev.vars) defined.push_back(&kv);
  std::sort(defined.begin(), defined.end(), [](auto* a, auto* b) { return a->second.order < b->second.order; });
  std::vector<std::string> defined_names;
  for (auto* d : defined) defined_names.push_back(d->first);

  const auto is_vector = [](const Value& v) {
    return v.kind == Value::Kind::matrix && (v.cols == 1 || v.rows == 1) && !v.v.empty();
  };
  // N: the rows of t, else of the first run-log array, else of the first vector.
  std::size_t n = 0;
  std::string n_from;
  for (const auto& a : matlab_arrays())
    if (auto it = ev.vars.find(a.name); it != ev.vars.end() && it->second.value.kind == Value::Kind::matrix &&
                                        !it->second.value.v.empty()) {
      const Value& v = it->second.value;
      n = a.width == 1 ? v.v.size() : (v.cols == a.width || v.rows != a.width ? v.rows : v.cols);
      n_from = it->first;
      break;
    }
  if (n_from.empty())
    for (auto* d : defined)
      if (is_vector(d->second.value) && d->second.value.v.size() > 1) {
        n = d->second.value.v.size();
        n_from = d->first;
        break;
      }
  if (n_from.empty())
    return error(0, "no run-log arrays (expected t, x_angle_meas, y_angle_meas, IMU_Acc1, … as N×1 and N×3 "
                    "arrays, log-format.md; the file defines: " +
                        (defined_names.empty() ? std::string("nothing") : name_list(defined_names, "arrays")) + ")");

  std::vector<std::string> names;
  std::vector<RunLog::Column> data;
  std::vector<std::uint32_t> t_lines;
  std::vector<std::string> ignored;
  std::vector<bool> used(defined.size(), false);
  const auto mark_used = [&](std::string_view array) {
    for (std::size_t i = 0; i < defined.size(); ++i)
      if (defined[i]->first == array) used[i] = true;
  };
  for (const auto& a : matlab_arrays()) {
    auto it = ev.vars.find(a.name);
    if (it == ev.vars.end()) continue;
    mark_used(a.name);
    const Value& v = it->second.value;
    if (v.kind != Value::Kind::matrix)
      return error(it->second.line, std::string(a.name) + " is not a numeric array");
    bool transposed = false;
    if (a.width == 1 && is_vector(v) && v.v.size() == n) {
      // N×1 or 1×N: the same elements.
    } else if (a.width == 3 && v.rows == n && v.cols == 3) {
    } else if (a.width == 3 && v.rows == 3 && v.cols == n) {
      transposed = true;
    } else if (v.v.empty()) {
      continue;  // [] : not recorded
    } else {
      return error(it->second.line, std::string(a.name) + " is " + std::to_string(v.rows) + "x" +
                                        std::to_string(v.cols) + ", expected " + std::to_string(n) + "x" +
                                        std::to_string(a.width) + " (N = " + std::to_string(n) + ", the rows of " +
                                        n_from + ")");
    }
    if (std::all_of(v.v.begin(), v.v.end(), [](double x) { return std::isnan(x); })) continue;  // not recorded
    for (std::size_t k = 0; k < v.v.size(); ++k)
      if (std::isinf(v.v[k]))
        return error(v.at[k], std::string(a.name) + ": Inf is not a value a run log can hold (NaN marks a missing one)");
    for (std::size_t c = 0; c < a.width; ++c) {
      RunLog::Column col(n);
      for (std::size_t i = 0; i < n; ++i) col[i] = a.width == 1 ? v.v[i] : transposed ? v.v[c * n + i] : v.v[i * 3 + c];
      names.emplace_back(a.columns[c]);
      data.push_back(std::move(col));
    }
    if (a.name == "t") t_lines = v.at;
  }
  // Other variables of N rows are columns of their own name (log-format.md keeps
  // unknown columns); scalars are settings and are dropped silently.
  for (std::size_t i = 0; i < defined.size(); ++i) {
    if (used[i]) continue;
    const auto& [var, d] = *defined[i];
    const Value& v = d.value;
    if (v.kind == Value::Kind::matrix && v.v.size() <= 1) continue;
    // (A variable may be called NaN or Inf, which a CSV header cannot start with.)
    const bool fits = is_vector(v) && v.v.size() == n && std::find(names.begin(), names.end(), var) == names.end() &&
                      !parses_as_number(var) &&
                      std::none_of(v.v.begin(), v.v.end(), [](double x) { return std::isinf(x); });
    if (!fits) {
      ignored.push_back(var);
      continue;
    }
    names.push_back(var);
    data.emplace_back(v.v.begin(), v.v.end());
  }
  if (!ignored.empty() && report)
    report->warnings.push_back(file + ": ignored arrays that are not run-log columns of " + std::to_string(n) +
                               " rows: " + name_list(ignored, "arrays"));
  if (names.empty()) return error(0, "every run-log array is NaN (no values)");

  if (auto r = apply_column_map(names, data, options.column_map, file, 0); !r) return std::unexpected(r.error());
  for (const auto& want : options.required_columns)
    if (std::find(names.begin(), names.end(), want) == names.end()) {
      std::string needed;
      for (const auto& r : options.required_columns) needed += (needed.empty() ? "" : ", ") + r;
      return error(0, "no column '" + want + "' in the file (needed: " + needed + "; the file has: " +
                          name_list(names) + ")");
    }
  if (options.require_increasing_time) {
    const auto t_it = std::find(names.begin(), names.end(), "t");
    if (t_it != names.end()) {
      const RunLog::Column& t = data[static_cast<std::size_t>(t_it - names.begin())];
      double last = -std::numeric_limits<double>::infinity();
      std::size_t last_i = 0;
      for (std::size_t i = 0; i < t.size(); ++i) {
        if (std::isnan(t[i])) continue;
        const std::size_t at = i < t_lines.size() ? t_lines[i] : 0;
        // As the CSV reader: receive stamps repeat and may step back by jitter.
        if (t[i] < last - kTimeBackstepToleranceS) {
          std::string now, before;
          append_number(now, t[i]);
          append_number(before, last);
          return error(at, "t(" + std::to_string(i + 1) + "): time goes back, got " + now + " s after " + before +
                               " s at t(" + std::to_string(last_i + 1) +
                               ") (t must not decrease; repeated stamps are fine)");
        }
        if (t[i] >= last) {
          last = t[i];
          last_i = i;
        }
      }
    }
  }
  // One column without a value in a row: that row says nothing (and an empty CSV
  // line could not hold it).
  if (names.size() == 1) std::erase_if(data[0], [](double x) { return std::isnan(x); });
  const std::size_t rows = data[0].size();
  if (options.unwrap_angles)
    for (std::size_t c = 0; c < names.size(); ++c)
      if (names[c] == "x_angle_meas" || names[c] == "y_angle_meas") unwrap_deg(data[c]);
  if (report) report->lines_read = lines;
  RunLogAccess::assign(log, std::move(names), std::move(data), rows);
  return log;
}

}  // namespace imucal::detail
