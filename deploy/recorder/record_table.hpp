#pragma once
// A column store for one recorded topic, and MAT-file output (matio, MAT v5) that Matlab and
// Python (scipy.io.loadmat) read: one struct per topic, one field per column. Scalar columns become
// N x 1 doubles, vector columns N x width doubles (rows shorter than the widest are padded with NaN:
// a wrong-length sample stays visible in the record), text columns N x 1 cell arrays of char.
#include <map>
#include <string>
#include <vector>

namespace hil::record {

class Table final {
 public:
  void scalar(const std::string& column, double value) { scalars_[column].push_back(value); }
  void vector(const std::string& column, const std::vector<double>& value) { vectors_[column].push_back(value); }
  void text(const std::string& column, const std::string& value) { texts_[column].push_back(value); }
  void end_row() { ++rows_; }
  size_t rows() const { return rows_; }

  const std::map<std::string, std::vector<double>>& scalars() const { return scalars_; }
  const std::map<std::string, std::vector<std::vector<double>>>& vectors() const { return vectors_; }
  const std::map<std::string, std::vector<std::string>>& texts() const { return texts_; }

 private:
  size_t rows_ = 0;
  std::map<std::string, std::vector<double>> scalars_;
  std::map<std::string, std::vector<std::vector<double>>> vectors_;
  std::map<std::string, std::vector<std::string>> texts_;
};

// Writes every table as a struct variable named after its key ("plant/truth" -> plant_truth).
// Throws std::runtime_error naming the file if it cannot be written.
void write_mat(const std::string& path, const std::map<std::string, Table>& tables);

// Reads back one numeric field of one struct (for tests): returns rows x cols column-major data.
std::vector<double> read_mat_field(const std::string& path, const std::string& struct_name, const std::string& field,
                                   size_t* rows, size_t* cols);

}  // namespace hil::record
