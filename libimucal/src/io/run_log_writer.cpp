// Run-log writers: format_run_log/write_run_log for a whole RunLog and the
// streaming RunLogWriter. Both go through append_preamble/append_row, so the text
// is the same byte for byte.

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <imucal/run_log.hpp>

#include "file_io.hpp"
#include "run_log_text.hpp"

namespace imucal {

namespace {

std::string unwritable_message(const std::string& column, std::size_t row, double value) {
  return "column " + column + ", row " + std::to_string(row + 1) +
         (std::isinf(value) ? ": Inf cannot be written (the format has no text for it)"
                            : ": a one-column row without a value cannot be written (it would "
                              "read back as a blank line)");
}

// The whole text, or the (column, row) of a value that cannot be written.
Result<std::string> format_checked(const RunLog& log) {
  const auto& names = log.column_names();
  const auto& data = detail::RunLogAccess::data(log);
  const auto order = detail::output_order(names);
  const auto decimals = detail::output_decimals(names, order);
  std::string out;
  out.reserve(64 + log.rows() * log.columns() * 10);
  detail::append_preamble(out, log.metadata, names, order);

  std::vector<std::size_t> by_row(log.row_comments.size());
  for (std::size_t i = 0; i < by_row.size(); ++i) by_row[i] = i;
  std::stable_sort(by_row.begin(), by_row.end(), [&](std::size_t a, std::size_t b) {
    return log.row_comments[a].row < log.row_comments[b].row;
  });
  for (const auto& c : log.row_comments) detail::check_meta(c.key, c.value);
  std::size_t next_comment = 0;
  auto comments_before = [&](std::size_t row) {
    for (; next_comment < by_row.size() && log.row_comments[by_row[next_comment]].row <= row;
         ++next_comment) {
      const auto& c = log.row_comments[by_row[next_comment]];
      detail::append_comment(out, c.key, c.value);
    }
  };

  for (std::size_t r = 0; r < log.rows(); ++r) {
    comments_before(r);
    if (auto bad = detail::append_row(out, order, decimals, [&](std::size_t i) { return data[i][r]; }))
      return fail(Errc::invalid_data, unwritable_message(names[*bad], r, data[*bad][r]));
  }
  comments_before(std::numeric_limits<std::size_t>::max());
  return out;
}

}  // namespace

std::string format_run_log(const RunLog& log) {
  auto text = format_checked(log);
  if (!text) throw std::invalid_argument("format_run_log: " + text.error().message);
  return std::move(*text);
}

Result<void> write_run_log(const std::filesystem::path& path, const RunLog& log) {
  auto text = format_checked(log);
  if (!text) {
    text.error().file = path.string();
    return std::unexpected(text.error());
  }
  return detail::write_whole_file(path, *text);
}

struct RunLogWriter::Impl {
  static constexpr std::size_t kBufferBytes = 64 * 1024;
  detail::OutFile file;
  std::vector<std::string> names;
  std::vector<std::size_t> order;
  std::vector<int> decimals;  // per output position
  std::string buffer;
  std::size_t rows = 0;

  Result<void> drain() {
    auto r = file.write(buffer);
    buffer.clear();  // after a failed write the file is incomplete either way
    return r;
  }
};

RunLogWriter::RunLogWriter() = default;
RunLogWriter::~RunLogWriter() {
  if (is_open()) (void)close();
}
RunLogWriter::RunLogWriter(RunLogWriter&&) noexcept = default;
RunLogWriter& RunLogWriter::operator=(RunLogWriter&& other) noexcept {
  if (this != &other) {
    if (is_open()) (void)close();
    impl_ = std::move(other.impl_);
  }
  return *this;
}

bool RunLogWriter::is_open() const noexcept { return impl_ && impl_->file.is_open(); }

Result<void> RunLogWriter::open(const std::filesystem::path& path,
                                const std::vector<std::pair<std::string, std::string>>& metadata,
                                std::vector<std::string> column_names) {
  if (is_open()) throw std::logic_error("RunLogWriter::open: already open");
  auto impl = std::make_unique<Impl>();
  impl->order = detail::output_order(column_names);
  impl->buffer.reserve(Impl::kBufferBytes + 4096);
  detail::append_preamble(impl->buffer, metadata, column_names, impl->order);  // throws on bad names
  impl->decimals = detail::output_decimals(column_names, impl->order);
  impl->names = std::move(column_names);
  if (auto r = impl->file.open(path); !r) return r;
  if (auto r = impl->drain(); !r) return r;
  impl_ = std::move(impl);
  return {};
}

Result<void> RunLogWriter::write_row(std::span<const double> values) {
  if (!is_open()) throw std::logic_error("RunLogWriter::write_row: not open");
  if (values.size() != impl_->names.size())
    throw std::invalid_argument("RunLogWriter::write_row: got " + std::to_string(values.size()) +
                                " values for " + std::to_string(impl_->names.size()) + " columns");
  if (auto bad = detail::append_row(impl_->buffer, impl_->order, impl_->decimals,
                                    [&](std::size_t i) { return values[i]; }))
    return fail(Errc::invalid_data, unwritable_message(impl_->names[*bad], impl_->rows, values[*bad]),
                impl_->file.name());
  ++impl_->rows;
  if (impl_->buffer.size() >= Impl::kBufferBytes) return impl_->drain();
  return {};
}

Result<void> RunLogWriter::write_comment(std::string_view key, std::string_view value) {
  if (!is_open()) throw std::logic_error("RunLogWriter::write_comment: not open");
  detail::check_meta(key, value);
  detail::append_comment(impl_->buffer, key, value);
  return {};
}

Result<void> RunLogWriter::flush() {
  if (!is_open()) throw std::logic_error("RunLogWriter::flush: not open");
  if (auto r = impl_->drain(); !r) return r;
  return impl_->file.sync();
}

Result<void> RunLogWriter::close() {
  if (!is_open()) return {};
  auto r = flush();
  auto c = impl_->file.close();
  impl_.reset();
  if (!r) return r;
  return c;
}

}  // namespace imucal
