#pragma once
// CSV as spreadsheets and pandas read it: a header row, comma separated, fields quoted when they hold
// a comma or a quote. Lines starting with '#' before the header are comments (provenance of the data).
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cor {

class CsvTable {
 public:
  CsvTable(std::vector<std::string> header, std::vector<std::vector<std::string>> rows,
           std::string source_name, std::vector<size_t> line_numbers);

  const std::vector<std::string>& header() const { return header_; }
  size_t size() const { return rows_.size(); }
  bool has_column(const std::string& name) const { return find_column(name).has_value(); }
  std::optional<size_t> find_column(const std::string& name) const;
  // Throws an Error naming the file when the column is missing.
  size_t column(const std::string& name) const;

  const std::string& field(size_t row, size_t column) const { return rows_[row][column]; }
  // Parses the field as a number; the error names the file, line and column.
  double number(size_t row, size_t column) const;
  // Empty field -> nullopt.
  std::optional<double> optional_number(size_t row, size_t column) const;
  // "file:line" of a data row, for messages.
  std::string where(size_t row) const;

 private:
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::string source_name_;
  std::vector<size_t> line_numbers_;
};

CsvTable parse_csv(const std::string& text, const std::string& source_name);
CsvTable read_csv(const std::filesystem::path& path);

class CsvWriter {
 public:
  explicit CsvWriter(std::vector<std::string> header, std::vector<std::string> comments = {});
  CsvWriter& add_row(const std::vector<std::string>& fields);
  std::string str() const;
  void save(const std::filesystem::path& path) const;  // atomic

 private:
  size_t columns_;
  std::string text_;
};

std::string csv_escape(const std::string& field);

}  // namespace cor
