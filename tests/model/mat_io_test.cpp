// MAT import (matio): files written here with matio directly, as a ph_fem user would export them from
// Matlab, read back into an identical model; and the library's own export round trip.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <string>
#include <vector>

#include <matio.h>

#include "model/building.hpp"
#include "model/mat_io.hpp"
#include "model/reduction.hpp"
#include "tests/model/test_paths.hpp"

namespace {

using namespace hil::model;

const PhModel& paper() {
  static const PhModel m = load_model(hil::test::paper_building());
  return m;
}

std::string temp_path(const std::string& stem) {
  return "/tmp/hil_mat_io_test_" + std::to_string(::getpid()) + "_" + stem + ".mat";
}

// Writes the named dense matrices with matio (MAT v5, or v7.3 when asked).
void write_mat(const std::string& path, const std::vector<std::pair<std::string, Eigen::MatrixXd>>& vars,
               mat_ft version = MAT_FT_MAT5) {
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, version);
  ASSERT_NE(mat, nullptr) << path;
  for (auto [name, X] : vars) {
    size_t dims[2] = {static_cast<size_t>(X.rows()), static_cast<size_t>(X.cols())};
    matvar_t* v = Mat_VarCreate(name.c_str(), MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, X.data(), 0);
    ASSERT_NE(v, nullptr);
    ASSERT_EQ(Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE), 0);
    Mat_VarFree(v);
  }
  Mat_Close(mat);
}

// Writes X as a sparse matrix, the way ph_fem keeps its FEM matrices.
void write_sparse(mat_t* mat, const char* name, const Eigen::MatrixXd& X) {
  std::vector<mat_uint32_t> ir, jc{0};
  std::vector<double> data;
  for (Eigen::Index c = 0; c < X.cols(); ++c) {
    for (Eigen::Index r = 0; r < X.rows(); ++r)
      if (X(r, c) != 0.0) {
        ir.push_back(static_cast<mat_uint32_t>(r));
        data.push_back(X(r, c));
      }
    jc.push_back(static_cast<mat_uint32_t>(ir.size()));
  }
  mat_sparse_t s{};
  s.nzmax = static_cast<mat_uint32_t>(data.size());
  s.ir = ir.data();
  s.nir = static_cast<mat_uint32_t>(ir.size());
  s.jc = jc.data();
  s.njc = static_cast<mat_uint32_t>(jc.size());
  s.ndata = static_cast<mat_uint32_t>(data.size());
  s.data = data.data();
  size_t dims[2] = {static_cast<size_t>(X.rows()), static_cast<size_t>(X.cols())};
  matvar_t* v = Mat_VarCreate(name, MAT_C_SPARSE, MAT_T_DOUBLE, 2, dims, &s, MAT_F_DONT_COPY_DATA);
  ASSERT_NE(v, nullptr);
  ASSERT_EQ(Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(v);
}

void expect_same_ph(const PhModel& a, const PhModel& b) {
  ASSERT_EQ(a.n_state(), b.n_state());
  EXPECT_TRUE(a.J == b.J);
  EXPECT_TRUE(a.R == b.R);
  EXPECT_TRUE(a.Q == b.Q);
  EXPECT_TRUE(a.B == b.B);
}

TEST(MatImport, Version73FileIsRead) {
  // Matlab's -v7.3 files are HDF5; matio reads them when built with HDF5 (Debian's is).
  const PhModel& m = paper();
  const std::string path = temp_path("v73");
  write_mat(path, {{"M", m.M}, {"K", m.K}, {"D", m.D}, {"F_u", m.Fu}}, MAT_FT_MAT73);
  const PhModel r = load_mat_model(path);
  std::remove(path.c_str());
  EXPECT_TRUE(r.K == m.K);
  expect_same_ph(r, m);
}

TEST(MatImport, SecondOrderFormIsIdentical) {
  const PhModel& m = paper();
  const std::string path = temp_path("mkd");
  write_mat(path, {{"M", m.M}, {"K", m.K}, {"D", m.D}, {"F_u", m.Fu}});
  const PhModel r = load_mat_model(path);
  std::remove(path.c_str());
  EXPECT_TRUE(r.M == m.M);
  EXPECT_TRUE(r.K == m.K);
  EXPECT_TRUE(r.D == m.D);
  EXPECT_TRUE(r.Fu == m.Fu);
  expect_same_ph(r, m);
  EXPECT_EQ(r.n_dof(), 152);
  EXPECT_EQ(r.n_inputs(), 28);
  EXPECT_EQ(r.n_sensors(), 0);
  EXPECT_EQ(r.actuators.size(), 28u);
  EXPECT_EQ(r.actuators[0].name, "u1");
  // Imported models reduce like built ones.
  ReductionOptions opt;
  opt.n_modes = 10;
  EXPECT_LT((reduce_modal(r, opt).frequencies_hz - natural_frequencies_hz(m, 10)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(MatImport, SparseMatricesAsPhFemWritesThem) {
  const PhModel& m = paper();
  const std::string path = temp_path("sparse");
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
  ASSERT_NE(mat, nullptr);
  write_sparse(mat, "M", m.M);
  write_sparse(mat, "K", m.K);
  write_sparse(mat, "D", m.D);
  write_sparse(mat, "Fu", m.Fu);
  Mat_Close(mat);
  const PhModel r = load_mat_model(path);
  std::remove(path.c_str());
  EXPECT_TRUE(r.M == m.M);
  EXPECT_TRUE(r.K == m.K);
  EXPECT_TRUE(r.Fu == m.Fu);
  expect_same_ph(r, m);
}

TEST(MatImport, PortHamiltonianFormIsIdentical) {
  const PhModel& m = paper();
  const std::string path = temp_path("jrq");
  write_mat(path, {{"J", m.J}, {"R", m.R}, {"Q", m.Q}, {"B", m.B}, {"C", m.C}, {"x0", m.x0}, {"u_max", m.u_max}});
  const PhModel r = load_mat_model(path);
  std::remove(path.c_str());
  expect_same_ph(r, m);
  EXPECT_TRUE(r.C == m.C);
  EXPECT_TRUE(r.x0 == m.x0);
  EXPECT_TRUE(r.u_max == m.u_max);
  // The canonical structure is recognised: M, K, D recovered, so modal reduction works.
  EXPECT_EQ(r.n_dof(), 152);
  EXPECT_TRUE(r.K == m.K);
  EXPECT_TRUE(r.D == m.D);
  EXPECT_LT((r.M - m.M).norm(), 1e-9 * m.M.norm());
  EXPECT_DOUBLE_EQ(hamiltonian(r, r.x0), hamiltonian(m, m.x0));
}

TEST(MatImport, GeneralPortHamiltonianModel) {
  // A non-canonical J (a gyroscopic coupling) stays a general pH model without M, K.
  Eigen::MatrixXd J(2, 2), R(2, 2), Q(2, 2), B(2, 1);
  J << 0, 1, -1, 0;
  R << 0.1, 0, 0, 0.2;
  Q << 2, 0.5, 0.5, 1;
  B << 1, 0;
  const std::string path = temp_path("general");
  write_mat(path, {{"J", J}, {"R", R}, {"Q", Q}, {"B", B}});
  const PhModel r = load_mat_model(path);
  std::remove(path.c_str());
  EXPECT_EQ(r.n_state(), 2);
  EXPECT_EQ(r.n_dof(), 0);
  EXPECT_TRUE(r.J == J);
  EXPECT_TRUE(r.Q == Q);
  EXPECT_THROW(reduce_modal(r, ReductionOptions{}), std::invalid_argument);
}

TEST(MatExport, RoundTripOfThePaperTower) {
  const PhModel& m = paper();
  const std::string path = temp_path("roundtrip");
  save_mat_model(m, path);
  const PhModel r = load_mat_model(path);
  std::remove(path.c_str());
  EXPECT_TRUE(r.M == m.M);
  EXPECT_TRUE(r.K == m.K);
  EXPECT_TRUE(r.D == m.D);
  EXPECT_TRUE(r.Fu == m.Fu);
  expect_same_ph(r, m);
  EXPECT_TRUE(r.C == m.C);
  EXPECT_TRUE(r.x0 == m.x0);
  EXPECT_TRUE(r.u_max == m.u_max);
  ASSERT_EQ(r.sensors.size(), m.sensors.size());
  for (std::size_t i = 0; i < m.sensors.size(); ++i) EXPECT_EQ(r.sensors[i].noise_std, m.sensors[i].noise_std);
}

TEST(MatImport, ErrorsNameTheVariable) {
  const PhModel& m = paper();
  const std::string path = temp_path("bad");
  write_mat(path, {{"M", m.M}, {"K", m.K}, {"D", m.D}});  // no F_u
  try {
    load_mat_model(path);
    FAIL();
  } catch (const BuildingError& e) {
    EXPECT_EQ(e.key(), "F_u");
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  write_mat(path, {{"M", m.M}, {"K", m.K.topLeftCorner(10, 10)}, {"D", m.D}, {"F_u", m.Fu}});
  try {
    load_mat_model(path);
    FAIL();
  } catch (const BuildingError& e) {
    EXPECT_EQ(e.key(), "K");
    EXPECT_NE(std::string(e.what()).find("152 x 152"), std::string::npos) << e.what();
  }
  write_mat(path, {{"X", m.M}});
  EXPECT_THROW(load_mat_model(path), BuildingError);
  std::remove(path.c_str());
  EXPECT_THROW(load_mat_model("/nonexistent/model.mat"), BuildingError);
}

}  // namespace
