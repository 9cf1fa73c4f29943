#include "deploy/recorder/record_table.hpp"

#include <matio.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace hil::record {
namespace {

std::string var_name(const std::string& key) {
  std::string s = key;
  for (char& c : s) if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

matvar_t* make_double(size_t rows, size_t cols, std::vector<double>& data) {
  size_t dims[2] = {rows, cols};
  return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, data.data(), 0);
}

matvar_t* make_char(const std::string& s) {
  size_t dims[2] = {1, s.size()};
  return Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UINT8, 2, dims, const_cast<char*>(s.data()), 0);
}

}  // namespace

void write_mat(const std::string& path, const std::map<std::string, Table>& tables) {
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
  if (!mat) throw std::runtime_error("recorder: cannot create MAT file '" + path + "'");
  for (const auto& [key, table] : tables) {
    std::vector<std::string> names;
    for (auto& [c, v] : table.scalars()) names.push_back(c);
    for (auto& [c, v] : table.vectors()) names.push_back(c);
    for (auto& [c, v] : table.texts()) names.push_back(c);
    std::vector<const char*> cnames;
    for (auto& n : names) cnames.push_back(n.c_str());
    size_t sdims[2] = {1, 1};
    matvar_t* st = Mat_VarCreateStruct(var_name(key).c_str(), 2, sdims, cnames.data(), static_cast<unsigned>(cnames.size()));
    // matio copies nothing with MAT_F_DONT_COPY_DATA unset? It references data until written: keep buffers alive.
    std::vector<std::vector<double>> buffers;
    buffers.reserve(names.size());
    for (auto& [c, v] : table.scalars()) {
      buffers.push_back(v);
      Mat_VarSetStructFieldByName(st, c.c_str(), 0, make_double(v.size(), 1, buffers.back()));
    }
    for (auto& [c, rows] : table.vectors()) {
      size_t width = 0;
      for (auto& r : rows) width = std::max(width, r.size());
      std::vector<double> data(rows.size() * width, std::numeric_limits<double>::quiet_NaN());
      for (size_t i = 0; i < rows.size(); ++i)
        for (size_t j = 0; j < rows[i].size(); ++j) data[j * rows.size() + i] = rows[i][j];  // column-major
      buffers.push_back(std::move(data));
      Mat_VarSetStructFieldByName(st, c.c_str(), 0, make_double(rows.size(), width, buffers.back()));
    }
    for (auto& [c, strings] : table.texts()) {
      size_t dims[2] = {strings.size(), 1};
      matvar_t* cell = Mat_VarCreate(nullptr, MAT_C_CELL, MAT_T_CELL, 2, dims, nullptr, 0);
      for (size_t i = 0; i < strings.size(); ++i) Mat_VarSetCell(cell, static_cast<int>(i), make_char(strings[i]));
      Mat_VarSetStructFieldByName(st, c.c_str(), 0, cell);
    }
    const int rc = Mat_VarWrite(mat, st, MAT_COMPRESSION_NONE);
    Mat_VarFree(st);
    if (rc != 0) {
      Mat_Close(mat);
      throw std::runtime_error("recorder: cannot write variable '" + var_name(key) + "' to '" + path + "'");
    }
  }
  Mat_Close(mat);
}

std::vector<double> read_mat_field(const std::string& path, const std::string& struct_name, const std::string& field,
                                   size_t* rows, size_t* cols) {
  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
  if (!mat) throw std::runtime_error("cannot open MAT file '" + path + "'");
  matvar_t* st = Mat_VarRead(mat, struct_name.c_str());
  if (!st) { Mat_Close(mat); throw std::runtime_error("no variable '" + struct_name + "' in " + path); }
  matvar_t* f = Mat_VarGetStructFieldByName(st, field.c_str(), 0);
  if (!f || f->class_type != MAT_C_DOUBLE) {
    Mat_VarFree(st); Mat_Close(mat);
    throw std::runtime_error("no numeric field '" + field + "' in " + struct_name);
  }
  *rows = f->dims[0];
  *cols = f->dims[1];
  const double* d = static_cast<const double*>(f->data);
  std::vector<double> out(d, d + (*rows) * (*cols));
  Mat_VarFree(st);
  Mat_Close(mat);
  return out;
}

}  // namespace hil::record
