#include "plant_sim/fast_kernels.hpp"

#include <cmath>
#include <new>
#include <vector>

#include <sunmatrix/sunmatrix_band.h>

namespace hil::plant {

namespace {

inline sunindextype len(N_Vector v) { return NV_LENGTH_S(v); }
inline double* dat(N_Vector v) { return NV_DATA_S(v); }

void linear_sum(sunrealtype a, N_Vector x, sunrealtype b, N_Vector y, N_Vector z) {
  const sunindextype n = len(z);
  const double *xd = dat(x), *yd = dat(y);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = a * xd[i] + b * yd[i];
}
void constant(sunrealtype c, N_Vector z) {
  const sunindextype n = len(z);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = c;
}
void prod(N_Vector x, N_Vector y, N_Vector z) {
  const sunindextype n = len(z);
  const double *xd = dat(x), *yd = dat(y);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] * yd[i];
}
void divide(N_Vector x, N_Vector y, N_Vector z) {
  const sunindextype n = len(z);
  const double *xd = dat(x), *yd = dat(y);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] / yd[i];
}
void scale(sunrealtype c, N_Vector x, N_Vector z) {
  const sunindextype n = len(z);
  const double* xd = dat(x);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = c * xd[i];
}
void absolute(N_Vector x, N_Vector z) {
  const sunindextype n = len(z);
  const double* xd = dat(x);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = std::abs(xd[i]);
}
void inverse(N_Vector x, N_Vector z) {
  const sunindextype n = len(z);
  const double* xd = dat(x);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = 1.0 / xd[i];
}
void add_const(N_Vector x, sunrealtype b, N_Vector z) {
  const sunindextype n = len(z);
  const double* xd = dat(x);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] + b;
}
sunrealtype dot(N_Vector x, N_Vector y) {
  const sunindextype n = len(x);
  const double *xd = dat(x), *yd = dat(y);
  double s = 0.0;
  for (sunindextype i = 0; i < n; ++i) s += xd[i] * yd[i];
  return s;
}
sunrealtype max_norm(N_Vector x) {
  const sunindextype n = len(x);
  const double* xd = dat(x);
  double m = 0.0;
  for (sunindextype i = 0; i < n; ++i) m = std::max(m, std::abs(xd[i]));
  return m;
}
sunrealtype wsqrsum(N_Vector x, N_Vector w) {
  const sunindextype n = len(x);
  const double *xd = dat(x), *wd = dat(w);
  double s = 0.0;
  for (sunindextype i = 0; i < n; ++i) {
    const double p = xd[i] * wd[i];
    s += p * p;
  }
  return s;
}
sunrealtype wrms_norm(N_Vector x, N_Vector w) { return std::sqrt(wsqrsum(x, w) / static_cast<double>(len(x))); }
void compare(sunrealtype c, N_Vector x, N_Vector z) {
  const sunindextype n = len(z);
  const double* xd = dat(x);
  double* zd = dat(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = std::abs(xd[i]) >= c ? 1.0 : 0.0;
}
int linear_combination(int nvec, sunrealtype* c, N_Vector* X, N_Vector z) {
  const sunindextype n = len(z);
  double* zd = dat(z);
  bool alias = false;  // z may be X[0] (documented); any other alias takes the element-wise path
  for (int j = 1; j < nvec; ++j) alias = alias || X[j] == z;
  if (alias) {
    for (sunindextype i = 0; i < n; ++i) {
      double s = 0.0;
      for (int j = 0; j < nvec; ++j) s += c[j] * dat(X[j])[i];
      zd[i] = s;
    }
    return 0;
  }
  const double* x0 = dat(X[0]);
  for (sunindextype i = 0; i < n; ++i) zd[i] = c[0] * x0[i];
  for (int j = 1; j < nvec; ++j) {
    const double* xj = dat(X[j]);
    const double cj = c[j];
    for (sunindextype i = 0; i < n; ++i) zd[i] += cj * xj[i];
  }
  return 0;
}
int scale_add_multi(int nvec, sunrealtype* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
  const sunindextype n = len(x);
  const double* xd = dat(x);
  for (int j = 0; j < nvec; ++j) {
    const double* yd = dat(Y[j]);
    double* zd = dat(Z[j]);
    const double aj = a[j];
    for (sunindextype i = 0; i < n; ++i) zd[i] = aj * xd[i] + yd[i];
  }
  return 0;
}
int dot_multi(int nvec, N_Vector x, N_Vector* Y, sunrealtype* dots) {
  for (int j = 0; j < nvec; ++j) dots[j] = dot(x, Y[j]);
  return 0;
}
int linear_sum_array(int nvec, sunrealtype a, N_Vector* X, sunrealtype b, N_Vector* Y, N_Vector* Z) {
  for (int j = 0; j < nvec; ++j) linear_sum(a, X[j], b, Y[j], Z[j]);
  return 0;
}
int scale_array(int nvec, sunrealtype* c, N_Vector* X, N_Vector* Z) {
  for (int j = 0; j < nvec; ++j) scale(c[j], X[j], Z[j]);
  return 0;
}
int const_array(int nvec, sunrealtype c, N_Vector* Z) {
  for (int j = 0; j < nvec; ++j) constant(c, Z[j]);
  return 0;
}
int wrms_norm_array(int nvec, N_Vector* X, N_Vector* W, sunrealtype* norms) {
  for (int j = 0; j < nvec; ++j) norms[j] = wrms_norm(X[j], W[j]);
  return 0;
}

// --- the block-diagonal direct solver ---------------------------------------------------------------------

struct BlockSolver {
  int n_blocks = 0;
  sunindextype n = 0;
  std::vector<double> inv2;  // per 2 x 2 block, row-major inverse
  std::vector<double> inv1;  // per 1 x 1 block
  sunindextype last_flag = 0;
};

BlockSolver* content(SUNLinearSolver s) { return static_cast<BlockSolver*>(s->content); }

SUNLinearSolver_Type block_type(SUNLinearSolver) { return SUNLINEARSOLVER_DIRECT; }
SUNLinearSolver_ID block_id(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
int block_initialize(SUNLinearSolver s) {
  content(s)->last_flag = 0;
  return SUNLS_SUCCESS;
}

int block_setup(SUNLinearSolver s, SUNMatrix A) {
  BlockSolver* c = content(s);
  if (SUNMatGetID(A) != SUNMATRIX_BAND || SM_COLUMNS_B(A) != c->n || SM_UBAND_B(A) < 1 || SM_LBAND_B(A) < 1) {
    c->last_flag = -1;
    return SUNLS_ILL_INPUT;
  }
  const sunindextype n = c->n;
  auto coupling_is_zero = [&](sunindextype i, sunindextype j) { return SM_ELEMENT_B(A, i, j) == 0.0; };
  for (int b = 0; b < c->n_blocks; ++b) {
    const sunindextype r = 2 * b;
    const double a11 = SM_ELEMENT_B(A, r, r), a12 = SM_ELEMENT_B(A, r, r + 1);
    const double a21 = SM_ELEMENT_B(A, r + 1, r), a22 = SM_ELEMENT_B(A, r + 1, r + 1);
    if (r + 2 < n && (!coupling_is_zero(r + 1, r + 2) || !coupling_is_zero(r + 2, r + 1))) {
      c->last_flag = -2;
      return SUNLS_PACKAGE_FAIL_UNREC;  // not the block structure this solver is for
    }
    const double det = a11 * a22 - a12 * a21;
    if (!(std::abs(det) > 0.0) || !std::isfinite(det)) {
      c->last_flag = r + 1;
      return SUNLS_LUFACT_FAIL;  // recoverable: the integrator retries with another step
    }
    double* inv = &c->inv2[4 * b];
    inv[0] = a22 / det;
    inv[1] = -a12 / det;
    inv[2] = -a21 / det;
    inv[3] = a11 / det;
  }
  for (sunindextype k = 2 * static_cast<sunindextype>(c->n_blocks); k < n; ++k) {
    if (k > 0 && (!coupling_is_zero(k, k - 1) || !coupling_is_zero(k - 1, k))) {
      c->last_flag = -2;
      return SUNLS_PACKAGE_FAIL_UNREC;
    }
    const double d = SM_ELEMENT_B(A, k, k);
    if (!(std::abs(d) > 0.0) || !std::isfinite(d)) {
      c->last_flag = k + 1;
      return SUNLS_LUFACT_FAIL;
    }
    c->inv1[k - 2 * c->n_blocks] = 1.0 / d;
  }
  c->last_flag = 0;
  return SUNLS_SUCCESS;
}

int block_solve(SUNLinearSolver s, SUNMatrix, N_Vector x, N_Vector b, sunrealtype) {
  const BlockSolver* c = content(s);
  const double* bd = dat(b);
  double* xd = dat(x);
  for (int k = 0; k < c->n_blocks; ++k) {
    const double* inv = &c->inv2[4 * k];
    const double b1 = bd[2 * k], b2 = bd[2 * k + 1];
    xd[2 * k] = inv[0] * b1 + inv[1] * b2;
    xd[2 * k + 1] = inv[2] * b1 + inv[3] * b2;
  }
  for (sunindextype k = 2 * static_cast<sunindextype>(c->n_blocks); k < c->n; ++k)
    xd[k] = c->inv1[k - 2 * c->n_blocks] * bd[k];
  return SUNLS_SUCCESS;
}

sunindextype block_last_flag(SUNLinearSolver s) { return content(s)->last_flag; }
int block_space(SUNLinearSolver s, long* lenrw, long* leniw) {
  *lenrw = static_cast<long>(content(s)->inv2.size() + content(s)->inv1.size());
  *leniw = 2;
  return SUNLS_SUCCESS;
}
int block_free(SUNLinearSolver s) {
  if (!s) return SUNLS_SUCCESS;
  delete content(s);
  s->content = nullptr;
  SUNLinSolFreeEmpty(s);
  return SUNLS_SUCCESS;
}

}  // namespace

void use_fast_serial_ops(N_Vector v) {
  N_Vector_Ops ops = v->ops;
  ops->nvlinearsum = linear_sum;
  ops->nvconst = constant;
  ops->nvprod = prod;
  ops->nvdiv = divide;
  ops->nvscale = scale;
  ops->nvabs = absolute;
  ops->nvinv = inverse;
  ops->nvaddconst = add_const;
  ops->nvdotprod = dot;
  ops->nvmaxnorm = max_norm;
  ops->nvwrmsnorm = wrms_norm;
  ops->nvcompare = compare;
  ops->nvlinearcombination = linear_combination;
  ops->nvscaleaddmulti = scale_add_multi;
  ops->nvdotprodmulti = dot_multi;
  ops->nvlinearsumvectorarray = linear_sum_array;
  ops->nvscalevectorarray = scale_array;
  ops->nvconstvectorarray = const_array;
  ops->nvwrmsnormvectorarray = wrms_norm_array;
  ops->nvdotprodlocal = dot;
  ops->nvmaxnormlocal = max_norm;
  ops->nvwsqrsumlocal = wsqrsum;
}

SUNLinearSolver make_block_diagonal_solver(N_Vector y, int n_blocks, SUNContext context) {
  const sunindextype n = NV_LENGTH_S(y);
  if (n_blocks < 0 || 2 * static_cast<sunindextype>(n_blocks) > n) return nullptr;
  SUNLinearSolver s = SUNLinSolNewEmpty(context);
  if (!s) return nullptr;
  auto* c = new (std::nothrow) BlockSolver;
  if (!c) {
    SUNLinSolFreeEmpty(s);
    return nullptr;
  }
  c->n_blocks = n_blocks;
  c->n = n;
  c->inv2.assign(4 * static_cast<size_t>(n_blocks), 0.0);
  c->inv1.assign(static_cast<size_t>(n - 2 * n_blocks), 0.0);
  s->content = c;
  s->ops->gettype = block_type;
  s->ops->getid = block_id;
  s->ops->initialize = block_initialize;
  s->ops->setup = block_setup;
  s->ops->solve = block_solve;
  s->ops->lastflag = block_last_flag;
  s->ops->space = block_space;
  s->ops->free = block_free;
  return s;
}

}  // namespace hil::plant
