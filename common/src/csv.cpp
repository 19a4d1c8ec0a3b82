#include "cor/common/csv.hpp"

#include <cstdio>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"

namespace cor {

CsvTable::CsvTable(std::vector<std::string> header, std::vector<std::vector<std::string>> rows,
                   std::string source_name, std::vector<size_t> line_numbers)
    : header_(std::move(header)),
      rows_(std::move(rows)),
      source_name_(std::move(source_name)),
      line_numbers_(std::move(line_numbers)) {}

std::optional<size_t> CsvTable::find_column(const std::string& name) const {
  for (size_t i = 0; i < header_.size(); ++i)
    if (header_[i] == name) return i;
  return std::nullopt;
}

size_t CsvTable::column(const std::string& name) const {
  auto index = find_column(name);
  if (!index) throw Error(source_name_ + ": missing column '" + name + "'");
  return *index;
}

std::string CsvTable::where(size_t row) const {
  return source_name_ + ":" + std::to_string(line_numbers_.at(row));
}

double CsvTable::number(size_t row, size_t column) const {
  return parse_double(field(row, column), where(row) + ": column '" + header_.at(column) + "'");
}

std::optional<double> CsvTable::optional_number(size_t row, size_t column) const {
  if (trim(field(row, column)).empty()) return std::nullopt;
  return number(row, column);
}

namespace {
// Splits one record; quoted fields may hold commas and doubled quotes (no embedded newlines).
std::vector<std::string> split_record(const std::string& line, const std::string& where) {
  std::vector<std::string> fields;
  std::string current;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        current += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        current += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.push_back(trim(current));
      current.clear();
    } else {
      current += c;
    }
  }
  if (quoted) throw Error(where + ": unterminated quote");
  fields.push_back(trim(current));
  return fields;
}
}  // namespace

CsvTable parse_csv(const std::string& text, const std::string& source_name) {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<size_t> lines;
  size_t line_number = 0;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find('\n', start);
    std::string line = text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    start = end == std::string::npos ? text.size() + 1 : end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    if (header.empty() && line[0] == '#') continue;
    const std::string where = source_name + ":" + std::to_string(line_number);
    auto fields = split_record(line, where);
    if (header.empty()) {
      header = std::move(fields);
      continue;
    }
    if (fields.size() != header.size())
      throw Error(where + ": " + std::to_string(fields.size()) + " fields, header has " +
                  std::to_string(header.size()));
    rows.push_back(std::move(fields));
    lines.push_back(line_number);
  }
  if (header.empty()) throw Error(source_name + ": empty CSV (no header row)");
  return CsvTable(std::move(header), std::move(rows), source_name, std::move(lines));
}

CsvTable read_csv(const std::filesystem::path& path) { return parse_csv(read_text_file(path), path.string()); }

std::string csv_escape(const std::string& field) {
  if (field.find_first_of(",\"\n") == std::string::npos) return field;
  std::string out = "\"";
  for (char c : field) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

CsvWriter::CsvWriter(std::vector<std::string> header, std::vector<std::string> notes)
    : columns_(header.size()), header_(std::move(header)), notes_(std::move(notes)) {
  add_row(header_);
}

namespace {
std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') out += '\\', out += c;
    else if (c == '\n') out += "\\n";
    else if (u < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", u);
      out += buf;
    } else out += c;
  }
  return out + "\"";
}

std::string json_list(const std::vector<std::string>& items, const char* indent) {
  std::string out = "[";
  for (size_t i = 0; i < items.size(); ++i) out += (i ? ",\n" : "\n") + std::string(indent) + json_string(items[i]);
  return out + (items.empty() ? "]" : "\n  ]");
}
}  // namespace

std::string CsvWriter::sidecar_json(const std::string& file_name) const {
  return "{\n  \"format\": \"cor.csv_notes\",\n  \"file\": " + json_string(file_name) + ",\n  \"columns\": " +
         json_list(header_, "    ") + ",\n  \"notes\": " + json_list(notes_, "    ") + "\n}\n";
}

std::filesystem::path CsvWriter::sidecar_path(const std::filesystem::path& csv_path) {
  std::filesystem::path p = csv_path;
  p += ".json";
  return p;
}

CsvWriter& CsvWriter::add_row(const std::vector<std::string>& fields) {
  if (fields.size() != columns_)
    throw Error("internal: CSV row with " + std::to_string(fields.size()) + " fields, expected " +
                std::to_string(columns_));
  for (size_t i = 0; i < fields.size(); ++i) {
    if (i) text_ += ',';
    text_ += csv_escape(fields[i]);
  }
  text_ += '\n';
  return *this;
}

std::string CsvWriter::str() const { return text_; }

void CsvWriter::save(const std::filesystem::path& path) const {
  write_file_atomic(path, text_);
  if (!notes_.empty()) write_file_atomic(sidecar_path(path), sidecar_json(path.filename().string()));
}

}  // namespace cor
