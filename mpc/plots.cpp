#include "mpc/plots.hpp"

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

namespace hil::mpc {

namespace {

namespace fs = std::filesystem;

bool run_gnuplot(const fs::path& dir, const std::string& script) {
  if (std::system("command -v gnuplot > /dev/null 2>&1") != 0) {
    std::cerr << "hil-ocp: gnuplot not found, figures skipped (install gnuplot-nox, see deploy/packages.txt)\n";
    return false;
  }
  const std::string cmd = "cd '" + dir.string() + "' && gnuplot '" + script + "' 2> '" + script + ".log'";
  if (std::system(cmd.c_str()) != 0) {
    std::cerr << "hil-ocp: gnuplot failed on " << (dir / script).string() << ", see " << script << ".log\n";
    return false;
  }
  return true;
}

// One figure in both terminals.
std::string figure(const std::string& name, const std::string& body) {
  std::ostringstream os;
  for (const char* term : {"pngcairo size 900,560 enhanced font 'sans,11'", "svg size 900,560 dynamic enhanced font 'sans,11'"}) {
    const bool png = std::string(term).rfind("png", 0) == 0;
    os << "set terminal " << term << "\nset output '" << name << (png ? ".png" : ".svg") << "'\n" << body << "\nunset output\n";
  }
  return os.str();
}

}  // namespace

std::vector<std::string> write_study_plots(const PaperStudy& study, const hil::model::PhModel& model,
                                           const fs::path& dir) {
  const std::string w = study.weight_key;
  const int N = study.n_steps;
  const bool have_top = !study.cases.empty() && study.cases[0].energy.top_displacement_m.size() > 0;
  {
    std::ofstream f(dir / ("series_" + w + ".csv"));
    f.precision(10);
    f << "t_s";
    for (const auto& c : study.cases) f << ",H_" << c.key << "_J,withdrawn_" << c.key << "_J" << (have_top ? ",top_ux_" + c.key + "_m" : "");
    f << "\n";
    for (int k = 0; k <= N; ++k) {
      f << study.cases[0].energy.t_s[k];
      for (const auto& c : study.cases) {
        f << "," << c.energy.hamiltonian_J[k] << "," << c.energy.withdrawn_cum_J[k];
        if (have_top) f << "," << c.energy.top_displacement_m[k];
      }
      f << "\n";
    }
  }
  const int m = model.n_inputs();
  {
    // Inputs held over [t_k, t_k+1): written at both ends for a staircase.
    std::ofstream f(dir / ("inputs_" + w + ".csv"));
    f.precision(8);
    f << "t_s";
    for (const auto& c : study.cases)
      for (int i = 0; i < m; ++i) f << ",u_" << c.key << "_" << i << "_kN";
    f << "\n";
    for (int k = 0; k < N; ++k)
      for (int e = 0; e < 2; ++e) {
        f << (k + e) * study.h_s;
        for (const auto& c : study.cases)
          for (int i = 0; i < m; ++i) f << "," << c.u_N(i, k) / 1e3;
        f << "\n";
      }
  }
  const int n_cases = static_cast<int>(study.cases.size());
  const int per = have_top ? 3 : 2;
  std::ostringstream gp;
  gp << "set datafile separator ','\nset key outside right top\nset grid\nset xlabel 't [s]'\n";
  auto series_plot = [&](int offset, const std::string& ylabel, const std::string& title, bool log) {
    std::ostringstream b;
    b << "set title '" << title << " (" << study.weight_label << ")'\nset ylabel '" << ylabel << "'\n"
      << (log ? "set logscale y\n" : "unset logscale y\n") << "plot ";
    for (int c = 0; c < n_cases; ++c)
      b << (c ? ", " : "") << "'series_" << w << ".csv' using 1:" << 2 + per * c + offset << " with lines lw 2 title '"
        << study.cases[static_cast<size_t>(c)].label << "'";
    b << "\nunset logscale y\n";
    return b.str();
  };
  std::vector<std::string> names;
  gp << figure("withdrawn_" + w, series_plot(1, "withdrawn energy -int u^T y [J]", "Withdrawn energy", false));
  names.push_back("withdrawn_" + w + ".png");
  gp << figure("hamiltonian_" + w, series_plot(0, "H(x(t)) [J]", "Hamiltonian", true));
  names.push_back("hamiltonian_" + w + ".png");
  if (have_top) {
    gp << figure("top_displacement_" + w,
                 series_plot(2, "mean u_x of the top level [m]", "Top-storey displacement", false));
    names.push_back("top_displacement_" + w + ".png");
  }
  double umax_kN = model.u_max.size() ? model.u_max.maxCoeff() / 1e3 : 100.0;
  for (int c = 1; c < n_cases; ++c) {
    const auto& cs = study.cases[static_cast<size_t>(c)];
    std::ostringstream b;
    b << "set title 'Control inputs, " << cs.label << " (" << study.weight_label << ")'\nset ylabel 'u [kN]'\n"
      << "set yrange [" << -1.15 * umax_kN << ":" << 1.15 * umax_kN << "]\nset key off\nplot ";
    for (int i = 0; i < m; ++i)
      b << (i ? ", " : "") << "'inputs_" << w << ".csv' using 1:" << 2 + c * m + i << " with lines lw 1 lc " << (i % 8) + 1;
    b << ", " << umax_kN << " with lines dt 2 lw 2 lc rgb 'black', " << -umax_kN
      << " with lines dt 2 lw 2 lc rgb 'black'\nset yrange [*:*]\nset key outside right top\n";
    gp << figure("inputs_" + w + "_" + cs.key, b.str());
    names.push_back("inputs_" + w + "_" + cs.key + ".png");
  }
  const std::string script = "plots_" + w + ".gp";
  {
    std::ofstream f(dir / script);
    f << gp.str();
  }
  if (!run_gnuplot(dir, script)) return {};
  return names;
}

std::vector<std::string> write_turnpike_plot(const std::vector<TurnpikeRow>& rows, const fs::path& dir) {
  {
    std::ofstream f(dir / "turnpike.csv");
    f.precision(10);
    f << "T_s,n_steps,integral_x2,integral_xQx_Js,withdrawn_J,solve_s\n";
    for (const auto& r : rows)
      f << r.horizon_s << "," << r.n_steps << "," << r.integral_x2 << "," << r.integral_w << "," << r.withdrawn_J << ","
        << r.solve_s << "\n";
  }
  for (size_t i = 0; i < rows.size(); ++i) {
    std::ofstream f(dir / ("turnpike_series_" + std::to_string(i) + ".csv"));
    f.precision(10);
    for (Eigen::Index k = 0; k < rows[i].x2.size(); ++k) f << rows[i].t_s[k] << "," << rows[i].x2[k] << "\n";
  }
  std::ostringstream b;
  b << "set datafile separator ','\nset grid\nset multiplot layout 1,2\n"
    << "set title 'integral of |x|^2 over [0,T]'\nset xlabel 'T [s]'\nset ylabel 'int |x|^2 dt'\nset logscale x 2\n"
    << "plot 'turnpike.csv' every ::1 using 1:3 with linespoints lw 2 pt 7 title 'pH cost, W = Q'\nunset logscale x\n"
    << "set title '|x(t)|^2 along the optimal trajectories'\nset xlabel 't [s]'\nset ylabel '|x|^2'\nset logscale y\nplot ";
  for (size_t i = 0; i < rows.size(); ++i)
    b << (i ? ", " : "") << "'turnpike_series_" << i << ".csv' using 1:2 with lines lw 2 title 'T = " << rows[i].horizon_s << " s'";
  b << "\nunset logscale y\nunset multiplot\n";
  {
    std::ofstream f(dir / "turnpike.gp");
    for (const char* term : {"pngcairo size 1100,480 enhanced font 'sans,11'", "svg size 1100,480 dynamic enhanced font 'sans,11'"}) {
      const bool png = std::string(term).rfind("png", 0) == 0;
      f << "set terminal " << term << "\nset output 'turnpike" << (png ? ".png" : ".svg") << "'\n" << b.str() << "unset output\n";
    }
  }
  if (!run_gnuplot(dir, "turnpike.gp")) return {};
  return {"turnpike.png"};
}

}  // namespace hil::mpc
