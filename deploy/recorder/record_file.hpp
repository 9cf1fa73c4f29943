#pragma once
// The record as it is written: one HDF5 file (docs/recorder.md, "The record (HDF5)"), appended to while the run
// goes and flushed at least once a second, so that a crash of any process, the recorder included, loses at
// most the samples of the last flush period; the writer holds no more than one flush period of samples.
//
// Layout: one group per topic, named after its key ("plant/truth" -> /plant_truth, attribute "topic" = the
// key), one dataset per column, one row per sample: scalar columns N (double), vector columns N x width (double,
// width at most 65536: longer samples are cut;
// a row shorter than the widest is padded with NaN, so a wrong-length sample stays visible; the width grows
// when a wider row comes), text columns N (fixed-length UTF-8 strings, cut at the column's size) and text-vector
// columns N x width of them. Every dataset carries the attribute "units" (a text; "" when the column has none).
// The root group carries the run's attributes (strings: program, commit, versions, scenario, ...).
//
// Crash safety: the file is written in HDF5's single-writer/multiple-reader mode (SWMR, HDF5 1.10+, latest
// file format): every group, dataset and attribute is created before the first sample, then only datasets
// grow, and HDF5 orders its metadata writes so that the file on disk is readable at any moment. A file whose
// writer was killed keeps the mark of an open SWMR writer: read it in SWMR read mode (h5py: File(path, "r",
// swmr=True); read_column below does so), or clear the mark with `h5clear -s FILE` (hdf5-tools) for readers
// that cannot. A file that was closed (close(), the destructor) opens in any HDF5 reader.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace hil::record {

enum class ColumnKind { kScalar, kVector, kText, kTextVector };

struct ColumnSpec {
  std::string name;
  ColumnKind kind = ColumnKind::kScalar;
  std::string units;           // the dataset's "units" attribute
  std::size_t text_size = 64;  // bytes of one string (kText, kTextVector); longer ones are cut
};

struct TopicSpec {
  std::string key;  // "plant/truth"
  std::vector<ColumnSpec> columns;
};

// The group name of a topic key: every character but [A-Za-z0-9] becomes '_'.
std::string group_name(std::string_view key);

class RecordFile;

// The rows of one topic: set the columns of a sample, then end_row(). A column not set in a row is NaN (an empty
// string for text). Rows are held until RecordFile::flush().
class TopicWriter final {
 public:
  void scalar(std::string_view column, double value);
  void vector(std::string_view column, const std::vector<double>& value);
  void text(std::string_view column, std::string_view value);
  void texts(std::string_view column, const std::vector<std::string>& value);
  void end_row();
  // Rows so far: written and held.
  std::size_t rows() const { return written_ + held_; }
  std::size_t held() const { return held_; }

 private:
  friend class RecordFile;
  struct Column;
  TopicWriter(std::int64_t group, const TopicSpec& spec, int deflate_level);  // group: an hid_t
  Column& find(std::string_view name, ColumnKind kind);
  Column& find_any(std::string_view name);
  void write_held();  // appends the held rows to the datasets and drops them
  void reopen(std::int64_t file);  // closes and opens every dataset again with its own chunk cache

  std::string key_;
  std::vector<std::unique_ptr<Column>> columns_;
  std::size_t written_ = 0;
  std::size_t held_ = 0;

 public:
  ~TopicWriter();
  TopicWriter(TopicWriter&&) noexcept;
  TopicWriter& operator=(TopicWriter&&) = delete;
  TopicWriter(const TopicWriter&) = delete;
};

class RecordFile final {
 public:
  // Creates (replaces) path with every topic's group and datasets and the root attributes, then enters SWMR
  // write mode. Throws std::runtime_error naming the file (and HDF5's reason) when it cannot.
  // deflate_level 1..9 compresses every chunk (HDF5's deflate filter; 0: none, the default); outside 0..9:
  // std::invalid_argument.
  RecordFile(const std::string& path, const std::vector<TopicSpec>& topics,
             const std::vector<std::pair<std::string, std::string>>& attributes, int deflate_level = 0);
  ~RecordFile();  // close(); errors are logged, not thrown
  RecordFile(const RecordFile&) = delete;
  RecordFile& operator=(const RecordFile&) = delete;

  // The topic of that key; throws std::out_of_range for a key not in the specs.
  TopicWriter& topic(std::string_view key);
  // Appends every held row to the file and flushes it (H5Fflush): what is flushed survives a crash.
  void flush();
  // flush(), then closes the file (clearing the SWMR mark). Further calls do nothing.
  void close();
  const std::string& path() const { return path_; }
  // The chunk cache (bytes) the open dataset of that column has now (for tests: docs/recorder.md, "Memory and
  // size"); throws like topic() and for an unknown column.
  std::size_t chunk_cache_bytes(std::string_view key, std::string_view column);

 private:
  std::string path_;
  std::int64_t file_ = -1;  // hid_t
  std::map<std::string, TopicWriter, std::less<>> topics_;
};

// Reads one numeric column of a record (for tests and tools; opens in SWMR read mode, so a file whose writer was
// killed reads too): rows x cols values, column-major (element (i, j) at j * rows + i); a scalar column has cols 1.
// Throws std::runtime_error naming the file, group or column when it is not there.
std::vector<double> read_column(const std::string& path, const std::string& group, const std::string& column,
                                std::size_t* rows, std::size_t* cols);
// Reads one text column (kText): one string per row.
std::vector<std::string> read_text_column(const std::string& path, const std::string& group, const std::string& column);
// Reads one string attribute of the root group ("" when absent).
std::string read_root_attribute(const std::string& path, const std::string& name);

}  // namespace hil::record
