#pragma once
// CSV as spreadsheets and pandas read it: a header row, comma separated, fields quoted when they hold
// a comma or a quote. What is written has no comment lines (plain `pandas.read_csv` loads it); its notes
// (provenance, column meanings) go to a sidecar FILE.json beside it. The reader still skips lines starting
// with '#' before the header, so that files written by older versions load.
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
  // notes: what the file is and how it was made; they go to the sidecar, never into the CSV.
  explicit CsvWriter(std::vector<std::string> header, std::vector<std::string> notes = {});
  CsvWriter& add_row(const std::vector<std::string>& fields);
  std::string str() const;  // the CSV: header row and data rows only
  // The CSV (atomic) and, when there are notes, the sidecar PATH.json (atomic):
  // {"format": "cor.csv_notes", "file": "<name>", "columns": [...], "notes": [...]}.
  void save(const std::filesystem::path& path) const;
  std::string sidecar_json(const std::string& file_name) const;
  const std::vector<std::string>& notes() const { return notes_; }
  static std::filesystem::path sidecar_path(const std::filesystem::path& csv_path);

 private:
  size_t columns_;
  std::vector<std::string> header_, notes_;
  std::string text_;
};

std::string csv_escape(const std::string& field);

}  // namespace cor
