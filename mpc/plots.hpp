#pragma once
// Figures of the paper's study, drawn by gnuplot (gnuplot-nox) from CSV time series written beside them:
// per weight, the withdrawn energy over time, the Hamiltonian over time (log scale), the top storey's
// displacement and the control inputs with their bounds, each as PNG and SVG. The gnuplot scripts stay in
// the output directory so a figure can be restyled and redrawn by hand.

#include <filesystem>
#include <string>
#include <vector>

#include "model/ph_model.hpp"
#include "mpc/paper_study.hpp"

namespace hil::mpc {

// Writes series_<weight>.csv, inputs_<weight>.csv, plots_<weight>.gp and runs gnuplot on it. Returns the
// PNG file names written (relative to dir); empty, with a message on stderr, if gnuplot is missing.
std::vector<std::string> write_study_plots(const PaperStudy& study, const hil::model::PhModel& model,
                                           const std::filesystem::path& dir);

// turnpike.csv, turnpike.gp -> turnpike.png / .svg.
std::vector<std::string> write_turnpike_plot(const std::vector<TurnpikeRow>& rows, const std::filesystem::path& dir);

}  // namespace hil::mpc
