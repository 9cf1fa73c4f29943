#include "model/mat_io.hpp"

#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include <matio.h>

#include "model/building.hpp"

namespace hil::model {

namespace {

struct MatCloser {
  void operator()(mat_t* m) const { Mat_Close(m); }
};
struct VarFreer {
  void operator()(matvar_t* v) const { Mat_VarFree(v); }
};
using MatFile = std::unique_ptr<mat_t, MatCloser>;
using MatVar = std::unique_ptr<matvar_t, VarFreer>;

template <typename T>
void copy_dense(const matvar_t* v, Eigen::MatrixXd& X) {
  const T* p = static_cast<const T*>(v->data);
  for (Eigen::Index i = 0; i < X.size(); ++i) X.data()[i] = static_cast<double>(p[i]);  // both column-major
}

// Reads variable `name` as a real matrix; nullopt if absent.
std::optional<Eigen::MatrixXd> read_matrix(mat_t* mat, const std::string& file, const char* name) {
  MatVar v(Mat_VarRead(mat, name));
  if (!v) return std::nullopt;
  if (v->rank != 2) throw BuildingError(file, name, 0, "must be a 2-D matrix, has rank " + std::to_string(v->rank));
  if (v->isComplex) throw BuildingError(file, name, 0, "must be real, is complex");
  const Eigen::Index rows = static_cast<Eigen::Index>(v->dims[0]), cols = static_cast<Eigen::Index>(v->dims[1]);
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(rows, cols);
  if (v->class_type == MAT_C_SPARSE) {
    const auto* s = static_cast<const mat_sparse_t*>(v->data);
    if (v->data_type != MAT_T_DOUBLE) throw BuildingError(file, name, 0, "sparse matrices must hold doubles");
    const double* data = static_cast<const double*>(s->data);
    for (Eigen::Index c = 0; c < cols && c + 1 < static_cast<Eigen::Index>(s->njc); ++c)
      for (mat_uint32_t k = s->jc[c]; k < s->jc[c + 1] && k < s->ndata; ++k) X(s->ir[k], c) = data[k];
    return X;
  }
  if (X.size() == 0) return X;
  switch (v->class_type) {
    case MAT_C_DOUBLE: copy_dense<double>(v.get(), X); break;
    case MAT_C_SINGLE: copy_dense<float>(v.get(), X); break;
    case MAT_C_INT32: copy_dense<std::int32_t>(v.get(), X); break;
    case MAT_C_INT64: copy_dense<std::int64_t>(v.get(), X); break;
    case MAT_C_UINT8: copy_dense<std::uint8_t>(v.get(), X); break;
    default:
      throw BuildingError(file, name, 0, "must be a numeric matrix (double, single, int32, int64, uint8 or sparse)");
  }
  if (!X.allFinite()) throw BuildingError(file, name, 0, "contains NaN or Inf");
  return X;
}

Eigen::VectorXd as_vector(const Eigen::MatrixXd& X, const std::string& file, const char* name, Eigen::Index n) {
  if (X.size() != n || (X.rows() != 1 && X.cols() != 1))
    throw BuildingError(file, name, 0, "must be a vector of " + std::to_string(n) + " entries, is " +
                                           std::to_string(X.rows()) + " x " + std::to_string(X.cols()));
  return Eigen::Map<const Eigen::VectorXd>(X.data(), n);
}

void require_size(const Eigen::MatrixXd& X, Eigen::Index r, Eigen::Index c, const std::string& file, const char* name) {
  if (X.rows() != r || X.cols() != c)
    throw BuildingError(file, name, 0, "must be " + std::to_string(r) + " x " + std::to_string(c) + ", is " +
                                           std::to_string(X.rows()) + " x " + std::to_string(X.cols()));
}

// True if J, R, Q have the canonical second-order structure (exactly, up to a relative tolerance).
bool canonical(const Eigen::MatrixXd& J, const Eigen::MatrixXd& R, const Eigen::MatrixXd& Q) {
  constexpr double kTol = 1e-12;
  if (J.rows() % 2 != 0) return false;
  const Eigen::Index n = J.rows() / 2;
  Eigen::MatrixXd J0 = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  J0.block(0, n, n, n) = -Eigen::MatrixXd::Identity(n, n);
  J0.block(n, 0, n, n) = Eigen::MatrixXd::Identity(n, n);
  if ((J - J0).cwiseAbs().maxCoeff() > kTol) return false;
  const double rs = std::max(1.0, R.cwiseAbs().maxCoeff()), qs = std::max(1.0, Q.cwiseAbs().maxCoeff());
  if (R.block(0, n, n, n).cwiseAbs().maxCoeff() > kTol * rs || R.block(n, 0, n, 2 * n).cwiseAbs().maxCoeff() > kTol * rs)
    return false;
  if (Q.block(0, n, n, n).cwiseAbs().maxCoeff() > kTol * qs || Q.block(n, 0, n, n).cwiseAbs().maxCoeff() > kTol * qs)
    return false;
  return true;
}

void write_matrix(mat_t* mat, const std::string& file, const char* name, const Eigen::MatrixXd& X) {
  size_t dims[2] = {static_cast<size_t>(X.rows()), static_cast<size_t>(X.cols())};
  Eigen::MatrixXd copy = X;  // matio wants a non-const pointer
  MatVar v(Mat_VarCreate(name, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, copy.data(), MAT_F_DONT_COPY_DATA));
  if (!v || Mat_VarWrite(mat, v.get(), MAT_COMPRESSION_ZLIB) != 0)
    throw BuildingError(file, name, 0, "cannot write the variable (disk full or file not writable?)");
}

}  // namespace

PhModel load_mat_model(const std::string& path) {
  MatFile mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!mat) throw BuildingError(path, "", 0, "cannot open as a MAT file (missing, unreadable, or not MAT v4/v5/v7.3)");
  auto M = read_matrix(mat.get(), path, "M");
  auto K = read_matrix(mat.get(), path, "K");
  PhModel model;
  if (M || K) {
    if (!M || !K) throw BuildingError(path, M ? "K" : "M", 0, "missing: M and K come together");
    auto D = read_matrix(mat.get(), path, "D");
    if (!D) throw BuildingError(path, "D", 0, "missing: give the damping matrix D (zeros for an undamped model)");
    auto Fu = read_matrix(mat.get(), path, "F_u");
    if (!Fu) Fu = read_matrix(mat.get(), path, "Fu");
    if (!Fu) throw BuildingError(path, "F_u", 0, "missing: give the actuator matrix F_u (n x m), or Fu");
    const Eigen::Index n = M->rows();
    require_size(*M, n, n, path, "M");
    require_size(*K, n, n, path, "K");
    require_size(*D, n, n, path, "D");
    require_size(*Fu, n, Fu->cols(), path, "F_u");
    try {
      model = make_ph_model(*M, *D, *K, *Fu);
    } catch (const std::invalid_argument& e) {
      throw BuildingError(path, "M, D, K", 0, e.what());
    }
  } else {
    auto J = read_matrix(mat.get(), path, "J");
    auto R = read_matrix(mat.get(), path, "R");
    auto Q = read_matrix(mat.get(), path, "Q");
    auto B = read_matrix(mat.get(), path, "B");
    if (!J || !R || !Q || !B)
      throw BuildingError(path, "", 0, "needs either M, K, D and F_u, or J, R, Q and B; found neither set complete");
    const Eigen::Index N = J->rows();
    require_size(*J, N, N, path, "J");
    require_size(*R, N, N, path, "R");
    require_size(*Q, N, N, path, "Q");
    require_size(*B, N, B->cols(), path, "B");
    if ((*J + J->transpose()).cwiseAbs().maxCoeff() > 1e-12 * std::max(1.0, J->cwiseAbs().maxCoeff()))
      throw BuildingError(path, "J", 0, "must be skew-symmetric");
    if (canonical(*J, *R, *Q)) {
      const Eigen::Index n = N / 2;
      Eigen::MatrixXd Qp = Q->topLeftCorner(n, n);
      Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (Qp + Qp.transpose()));
      if (llt.info() != Eigen::Success) throw BuildingError(path, "Q", 0, "its top-left block (M^-1) is not positive definite");
      const Eigen::MatrixXd Mm = llt.solve(Eigen::MatrixXd::Identity(n, n));
      try {
        model = make_ph_model(0.5 * (Mm + Mm.transpose()), R->topLeftCorner(n, n), Q->bottomRightCorner(n, n), B->topRows(n));
      } catch (const std::invalid_argument& e) {
        throw BuildingError(path, "J, R, Q", 0, e.what());
      }
      model.Q = *Q;  // keep the file's Q (bit for bit) rather than the re-inverted mass
      model.B = *B;
    } else {
      for (const auto& [X, nm] : {std::pair{&*R, "R"}, std::pair{&*Q, "Q"}}) {
        const double s = std::max(1.0, X->cwiseAbs().maxCoeff());
        if ((*X - X->transpose()).cwiseAbs().maxCoeff() > 1e-9 * s) throw BuildingError(path, nm, 0, "must be symmetric");
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (*X + X->transpose()));
        if (es.eigenvalues().minCoeff() < -1e-9 * s) throw BuildingError(path, nm, 0, "must be positive semidefinite");
      }
      model.J = *J;
      model.R = *R;
      model.Q = *Q;
      model.B = *B;
      model.C = Eigen::MatrixXd::Zero(0, N);
      model.x0 = Eigen::VectorXd::Zero(N);
      model.u_max = Eigen::VectorXd::Constant(B->cols(), std::numeric_limits<double>::infinity());
    }
  }
  const Eigen::Index N = model.n_state();
  const Eigen::Index m = model.n_inputs();
  if (auto C = read_matrix(mat.get(), path, "C")) {
    if (C->size() > 0) {
      require_size(*C, C->rows(), N, path, "C");
      model.C = *C;
    }
  }
  if (auto x0 = read_matrix(mat.get(), path, "x0")) model.x0 = as_vector(*x0, path, "x0", N);
  if (auto um = read_matrix(mat.get(), path, "u_max")) {
    model.u_max = as_vector(*um, path, "u_max", m);
    if ((model.u_max.array() <= 0.0).any()) throw BuildingError(path, "u_max", 0, "entries must be positive");
  }
  Eigen::VectorXd noise = Eigen::VectorXd::Zero(model.C.rows());
  if (auto ns = read_matrix(mat.get(), path, "sensor_noise_std")) {
    if (ns->size() > 0 || model.C.rows() > 0) noise = as_vector(*ns, path, "sensor_noise_std", model.C.rows());
  }
  for (Eigen::Index j = 0; j < m; ++j) {
    ActuatorInfo a;
    a.name = std::string(1, 'u').append(std::to_string(j + 1));
    a.force_max_N = model.u_max(j);
    model.actuators.push_back(a);
  }
  for (Eigen::Index i = 0; i < model.C.rows(); ++i) {
    SensorInfo s;
    s.name = std::string(1, 's').append(std::to_string(i + 1));
    s.noise_std = noise(i);
    model.sensors.push_back(s);
  }
  const auto slash = path.find_last_of('/');
  model.name = path.substr(slash == std::string::npos ? 0 : slash + 1);
  return model;
}

void save_mat_model(const PhModel& model, const std::string& path) {
  MatFile mat(Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5));
  if (!mat) throw BuildingError(path, "", 0, "cannot create the MAT file (directory missing or not writable?)");
  if (model.M.size() > 0) {
    write_matrix(mat.get(), path, "M", model.M);
    write_matrix(mat.get(), path, "K", model.K);
    write_matrix(mat.get(), path, "D", model.D);
    write_matrix(mat.get(), path, "F_u", model.Fu);
  }
  write_matrix(mat.get(), path, "J", model.J);
  write_matrix(mat.get(), path, "R", model.R);
  write_matrix(mat.get(), path, "Q", model.Q);
  write_matrix(mat.get(), path, "B", model.B);
  write_matrix(mat.get(), path, "C", model.C);
  write_matrix(mat.get(), path, "x0", model.x0);
  if (model.u_max.allFinite()) write_matrix(mat.get(), path, "u_max", model.u_max);
  Eigen::VectorXd noise(static_cast<Eigen::Index>(model.sensors.size()));
  for (std::size_t i = 0; i < model.sensors.size(); ++i) noise(static_cast<Eigen::Index>(i)) = model.sensors[i].noise_std;
  if (noise.size() == model.C.rows()) write_matrix(mat.get(), path, "sensor_noise_std", noise);
}

}  // namespace hil::model
