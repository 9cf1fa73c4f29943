#include "deploy/recorder/record_file.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <spdlog/spdlog.h>

namespace hil::record {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr hsize_t kScalarChunk = 1024;            // rows of one chunk of a scalar column (8 KiB)
constexpr hsize_t kVectorChunk[2] = {128, 32};    // rows x width of one chunk of a vector column (32 KiB)
constexpr hsize_t kTextChunkBytes = 32768;
constexpr hsize_t kMaxWidth = 65536;              // entries of a vector column's row; longer samples are cut

// HDF5's reason for the last failure: the innermost message of its error stack.
std::string hdf5_reason() {
  std::string reason;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD,
           [](unsigned n, const H5E_error2_t* e, void* out) -> herr_t {
             if (n == 0 && e->desc) *static_cast<std::string*>(out) = e->desc;
             return 0;
           },
           &reason);
  H5Eclear2(H5E_DEFAULT);
  return reason.empty() ? "unknown HDF5 error" : reason;
}

[[noreturn]] void fail(const std::string& what) { throw std::runtime_error(what + " (HDF5: " + hdf5_reason() + ")"); }

void quiet_hdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }  // errors become exceptions, not stderr dumps

// Closes an hid_t at scope exit.
struct Id {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~Id() { if (id >= 0) close(id); }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  operator hid_t() const { return id; }
};

hid_t string_type(std::size_t size) {
  hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, std::max<std::size_t>(size, 1));
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return t;
}

void write_string_attribute(hid_t object, const std::string& name, const std::string& value) {
  Id type(string_type(value.size()), H5Tclose);
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(object, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (attr < 0 || H5Awrite(attr, type, value.data()) < 0) fail("cannot write attribute '" + name + "'");
}

// Copies s into a fixed-length field of size n, cut at a UTF-8 character boundary.
void put_text(char* field, std::size_t n, std::string_view s) {
  std::size_t len = std::min(n, s.size());
  if (len < s.size())
    while (len > 0 && (static_cast<unsigned char>(s[len]) & 0xC0) == 0x80) --len;  // not inside a character
  std::memcpy(field, s.data(), len);
}

// A dataset's access properties: its own chunk cache of cache_bytes, 521 hash slots, w0 = 0.75 (HDF5's
// default). Not w0 = 1: that evicts only chunks read or written whole in one call, and the recorder writes
// every chunk in parts (one flush period at a time), so nothing was ever evicted but by a hash collision and
// the cache grew past its size (measured: +1.5 MiB/min, the 32 KiB chunk buffers of the vector columns).
hid_t access_plist(std::size_t cache_bytes) {
  hid_t dapl = H5Pcreate(H5P_DATASET_ACCESS);
  H5Pset_chunk_cache(dapl, 521, cache_bytes, 0.75);
  return dapl;
}

std::size_t chunk_cache_bytes(hid_t dataset) {
  Id dapl(H5Dget_access_plist(dataset), H5Pclose);
  size_t slots = 0, bytes = 0;
  double w0 = 0;
  if (dapl < 0 || H5Pget_chunk_cache(dapl, &slots, &bytes, &w0) < 0) return 0;
  return bytes;
}

}  // namespace

std::string group_name(std::string_view key) {
  std::string s(key);
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

struct TopicWriter::Column {
  ColumnSpec spec;
  std::string path;  // the dataset's path in the file: a slash, the group, a slash, the column
  std::size_t cache_bytes = 0;  // its chunk cache (access_plist)
  hid_t dataset = -1;
  hid_t type = -1;  // the file's type of one element (double, or a fixed-length string)
  hsize_t width = 0;  // vector columns: the dataset's current width
  std::vector<double> scalars;
  std::vector<std::vector<double>> vectors;
  std::vector<std::string> strings;
  std::vector<std::vector<std::string>> string_rows;
  std::size_t held() const {
    switch (spec.kind) {
      case ColumnKind::kScalar: return scalars.size();
      case ColumnKind::kVector: return vectors.size();
      case ColumnKind::kText: return strings.size();
      case ColumnKind::kTextVector: return string_rows.size();
    }
    return 0;
  }
  ~Column() {
    if (dataset >= 0) H5Dclose(dataset);
    if (type >= 0 && spec.kind != ColumnKind::kScalar && spec.kind != ColumnKind::kVector) H5Tclose(type);
  }
};

TopicWriter::TopicWriter(std::int64_t group, const TopicSpec& spec, int deflate_level) : key_(spec.key) {
  for (const ColumnSpec& c : spec.columns) {
    auto col = std::make_unique<Column>();
    col->spec = c;
    const bool two_d = c.kind == ColumnKind::kVector || c.kind == ColumnKind::kTextVector;
    const bool text = c.kind == ColumnKind::kText || c.kind == ColumnKind::kTextVector;
    col->type = text ? string_type(c.text_size) : H5T_NATIVE_DOUBLE;
    hsize_t dims[2] = {0, 0};
    // Rows unlimited, width bounded: one unlimited dimension gives the extensible-array chunk index, whose
    // memory levels off (two unlimited ones give a v2 B-tree, measured climbing ~3 MiB/min over a soak).
    hsize_t maxdims[2] = {H5S_UNLIMITED, kMaxWidth};
    hsize_t chunk[2];
    if (text) {
      const hsize_t row_bytes = std::max<hsize_t>(1, c.text_size) * (two_d ? 16 : 1);
      chunk[0] = std::max<hsize_t>(1, kTextChunkBytes / row_bytes);
      chunk[1] = 16;
    } else if (two_d) {
      chunk[0] = kVectorChunk[0];
      chunk[1] = kVectorChunk[1];
    } else {
      chunk[0] = kScalarChunk;
    }
    Id space(H5Screate_simple(two_d ? 2 : 1, dims, maxdims), H5Sclose);
    Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    H5Pset_chunk(dcpl, two_d ? 2 : 1, chunk);
    if (!text) H5Pset_fill_value(dcpl, H5T_NATIVE_DOUBLE, &kNaN);  // a row's missing entries read NaN
    if (deflate_level > 0 && H5Pset_deflate(dcpl, static_cast<unsigned>(deflate_level)) < 0)
      fail("cannot set deflate level " + std::to_string(deflate_level));
    // The chunk cache: room for the chunks a flush writes into (a band of chunks across a vector's width), no
    // more, so the memory stays that of one band per dataset instead of HDF5's default 1 MiB each (which
    // low-rate columns take many minutes to fill: a slow climb). Set again after SWMR starts (reopen()).
    const std::size_t chunk_bytes = text ? kTextChunkBytes : two_d ? kVectorChunk[0] * kVectorChunk[1] * 8 : kScalarChunk * 8;
    const std::size_t cache_bytes = two_d && !text ? 16 * chunk_bytes : 2 * chunk_bytes;  // vectors: widths to 512
    col->cache_bytes = cache_bytes;
    col->path.assign("/").append(group_name(spec.key)).append("/").append(c.name);  // not "/" + ...: GCC 12's -Wrestrict false positive
    Id dapl(access_plist(cache_bytes), H5Pclose);
    col->dataset = H5Dcreate2(static_cast<hid_t>(group), c.name.c_str(), col->type, space, H5P_DEFAULT, dcpl, dapl);
    if (col->dataset < 0) fail("cannot create dataset '" + c.name + "' of " + spec.key);
    write_string_attribute(col->dataset, "units", c.units);
    columns_.push_back(std::move(col));
  }
}

void TopicWriter::reopen(std::int64_t file) {
  for (auto& c : columns_) {
    if (H5Dclose(c->dataset) < 0) fail("cannot close '" + c->path + "'");
    c->dataset = -1;
    Id dapl(access_plist(c->cache_bytes), H5Pclose);
    c->dataset = H5Dopen2(static_cast<hid_t>(file), c->path.c_str(), dapl);
    if (c->dataset < 0) fail("cannot reopen '" + c->path + "'");
  }
}

TopicWriter::~TopicWriter() = default;
TopicWriter::TopicWriter(TopicWriter&&) noexcept = default;

TopicWriter::Column& TopicWriter::find(std::string_view name, ColumnKind kind) {
  for (auto& c : columns_)
    if (c->spec.name == name) {
      if (c->spec.kind != kind) throw std::logic_error("record: column '" + std::string(name) + "' of " + key_ + " has another kind");
      return *c;
    }
  throw std::logic_error("record: no column '" + std::string(name) + "' in " + key_);
}

TopicWriter::Column& TopicWriter::find_any(std::string_view name) {
  for (auto& c : columns_)
    if (c->spec.name == name) return *c;
  throw std::logic_error("record: no column '" + std::string(name) + "' in " + key_);
}

void TopicWriter::scalar(std::string_view column, double value) {
  Column& c = find(column, ColumnKind::kScalar);
  c.scalars.resize(held_);
  c.scalars.push_back(value);
}
void TopicWriter::vector(std::string_view column, const std::vector<double>& value) {
  Column& c = find(column, ColumnKind::kVector);
  c.vectors.resize(held_);
  c.vectors.push_back(value);
}
void TopicWriter::text(std::string_view column, std::string_view value) {
  Column& c = find(column, ColumnKind::kText);
  c.strings.resize(held_);
  c.strings.emplace_back(value);
}
void TopicWriter::texts(std::string_view column, const std::vector<std::string>& value) {
  Column& c = find(column, ColumnKind::kTextVector);
  c.string_rows.resize(held_);
  c.string_rows.push_back(value);
}

void TopicWriter::end_row() {
  ++held_;
  for (auto& c : columns_) {  // a column this row did not set: NaN, or empty
    if (c->held() >= held_) continue;
    switch (c->spec.kind) {
      case ColumnKind::kScalar: c->scalars.resize(held_, kNaN); break;
      case ColumnKind::kVector: c->vectors.resize(held_); break;
      case ColumnKind::kText: c->strings.resize(held_); break;
      case ColumnKind::kTextVector: c->string_rows.resize(held_); break;
    }
  }
}

void TopicWriter::write_held() {
  if (held_ == 0) return;
  const hsize_t n = held_, start = written_;
  for (auto& cp : columns_) {
    Column& c = *cp;
    const bool two_d = c.spec.kind == ColumnKind::kVector || c.spec.kind == ColumnKind::kTextVector;
    hsize_t width = c.width;
    if (c.spec.kind == ColumnKind::kVector)
      for (auto& r : c.vectors) width = std::max<hsize_t>(width, std::min<hsize_t>(r.size(), kMaxWidth));
    if (c.spec.kind == ColumnKind::kTextVector)
      for (auto& r : c.string_rows) width = std::max<hsize_t>(width, std::min<hsize_t>(r.size(), kMaxWidth));
    hsize_t dims[2] = {start + n, width};
    if (H5Dset_extent(c.dataset, dims) < 0) fail("cannot extend '" + c.spec.name + "' of " + key_);
    c.width = width;
    if (two_d && width == 0) continue;  // nothing to write: the rows are empty
    Id file_space(H5Dget_space(c.dataset), H5Sclose);
    hsize_t offset[2] = {start, 0}, count[2] = {n, width};
    H5Sselect_hyperslab(file_space, H5S_SELECT_SET, offset, nullptr, count, nullptr);
    Id mem_space(H5Screate_simple(two_d ? 2 : 1, count, nullptr), H5Sclose);
    herr_t rc = 0;
    switch (c.spec.kind) {
      case ColumnKind::kScalar:
        rc = H5Dwrite(c.dataset, H5T_NATIVE_DOUBLE, mem_space, file_space, H5P_DEFAULT, c.scalars.data());
        break;
      case ColumnKind::kVector: {
        std::vector<double> buf(n * width, kNaN);
        for (hsize_t i = 0; i < n; ++i)
          std::copy_n(c.vectors[i].begin(), std::min<hsize_t>(c.vectors[i].size(), width), buf.begin() + i * width);
        rc = H5Dwrite(c.dataset, H5T_NATIVE_DOUBLE, mem_space, file_space, H5P_DEFAULT, buf.data());
        break;
      }
      case ColumnKind::kText: {
        const std::size_t size = H5Tget_size(c.type);
        std::vector<char> buf(n * size, '\0');
        for (hsize_t i = 0; i < n; ++i) put_text(buf.data() + i * size, size, c.strings[i]);
        rc = H5Dwrite(c.dataset, c.type, mem_space, file_space, H5P_DEFAULT, buf.data());
        break;
      }
      case ColumnKind::kTextVector: {
        const std::size_t size = H5Tget_size(c.type);
        std::vector<char> buf(n * width * size, '\0');
        for (hsize_t i = 0; i < n; ++i)
          for (std::size_t j = 0; j < std::min<std::size_t>(c.string_rows[i].size(), width); ++j)
            put_text(buf.data() + (i * width + j) * size, size, c.string_rows[i][j]);
        rc = H5Dwrite(c.dataset, c.type, mem_space, file_space, H5P_DEFAULT, buf.data());
        break;
      }
    }
    if (rc < 0) fail("cannot write '" + c.spec.name + "' of " + key_);
  }
  for (auto& c : columns_) {  // drop the rows, keep nothing (shrink: the memory stays that of one period)
    std::vector<double>().swap(c->scalars);
    std::vector<std::vector<double>>().swap(c->vectors);
    std::vector<std::string>().swap(c->strings);
    std::vector<std::vector<std::string>>().swap(c->string_rows);
  }
  written_ += held_;
  held_ = 0;
}

RecordFile::RecordFile(const std::string& path, const std::vector<TopicSpec>& topics,
                       const std::vector<std::pair<std::string, std::string>>& attributes, int deflate_level)
    : path_(path) {
  if (deflate_level < 0 || deflate_level > 9)
    throw std::invalid_argument("recorder: deflate level " + std::to_string(deflate_level) + " is not in 0..9");
  quiet_hdf5();
  const std::string where = "recorder: cannot create the record '" + path + "'";
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST) < 0) fail(where);  // SWMR needs it
  H5AC_cache_config_t mdc;  // the metadata cache: at most 4 MiB (HDF5's default lets it grow to 32 MiB)
  mdc.version = H5AC__CURR_CACHE_CONFIG_VERSION;
  if (H5Pget_mdc_config(fapl, &mdc) >= 0) {
    mdc.max_size = 4 * 1024 * 1024;
    mdc.initial_size = std::min(mdc.initial_size, mdc.max_size);
    mdc.min_size = std::min(mdc.min_size, mdc.max_size);
    H5Pset_mdc_config(fapl, &mdc);
  }
  file_ = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  if (file_ < 0) fail(where);
  try {
    Id root(H5Gopen2(file_, "/", H5P_DEFAULT), H5Gclose);
    unsigned major = 0, minor = 0, release = 0;
    H5get_libversion(&major, &minor, &release);
    write_string_attribute(root, "hdf5_version", std::to_string(major) + "." + std::to_string(minor) + "." +
                                                     std::to_string(release));  // the library that wrote it
    for (const auto& [name, value] : attributes) write_string_attribute(root, name, value);
    for (const TopicSpec& spec : topics) {
      Id group(H5Gcreate2(file_, group_name(spec.key).c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      if (group < 0) fail(where + ": group for " + spec.key);
      write_string_attribute(group, "topic", spec.key);
      topics_.emplace(spec.key, TopicWriter(group.id, spec, deflate_level));
    }
    if (H5Fstart_swmr_write(file_) < 0) fail(where + ": SWMR write mode");
    // H5Fstart_swmr_write closes and reopens every open dataset with HDF5's default access properties: each
    // one's chunk cache is then 1 MiB (measured: H5Pget_chunk_cache of H5Dget_access_plist), and a scalar
    // column's 8 KiB chunks stayed cached until 128 of them had been written (21 minutes at 100 Hz): the
    // recorder grew by 1.55 MiB/min over a soak. Opening them again with their own access properties keeps
    // the caches at their bound (docs/recorder.md, "Memory and size").
    for (auto& [key, t] : topics_) t.reopen(file_);
  } catch (...) {
    topics_.clear();
    H5Fclose(file_);
    file_ = -1;
    throw;
  }
}

RecordFile::~RecordFile() {
  try {
    close();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
  }
}

TopicWriter& RecordFile::topic(std::string_view key) {
  auto it = topics_.find(key);
  if (it == topics_.end()) throw std::out_of_range("record: no topic '" + std::string(key) + "'");
  return it->second;
}

std::size_t RecordFile::chunk_cache_bytes(std::string_view key, std::string_view column) {
  return hil::record::chunk_cache_bytes(topic(key).find_any(column).dataset);
}

void RecordFile::flush() {
  if (file_ < 0) return;
  for (auto& [key, t] : topics_) t.write_held();
  if (H5Fflush(file_, H5F_SCOPE_GLOBAL) < 0) fail("recorder: cannot flush the record '" + path_ + "'");
}

void RecordFile::close() {
  if (file_ < 0) return;
  std::string error;
  try {
    flush();
  } catch (const std::exception& e) {
    error = e.what();
  }
  topics_.clear();  // closes the datasets
  const herr_t rc = H5Fclose(file_);
  file_ = -1;
  if (!error.empty()) throw std::runtime_error(error);
  if (rc < 0) fail("recorder: cannot close the record '" + path_ + "'");
}

namespace {


hid_t open_record(const std::string& path) {
  quiet_hdf5();
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl);
  if (f < 0) fail("cannot open the record '" + path + "'");
  return f;
}

hid_t open_dataset(hid_t file, const std::string& path, const std::string& group, const std::string& column) {
  hid_t d = H5Dopen2(file, ("/" + group + "/" + column).c_str(), H5P_DEFAULT);
  if (d < 0) fail("no column '" + column + "' in group '" + group + "' of " + path);
  return d;
}

}  // namespace

std::vector<double> read_column(const std::string& path, const std::string& group, const std::string& column,
                                std::size_t* rows, std::size_t* cols) {
  Id file(open_record(path), H5Fclose);
  Id ds(open_dataset(file, path, group, column), H5Dclose);
  Id type(H5Dget_type(ds), H5Tclose);
  if (H5Tget_class(type) != H5T_FLOAT) throw std::runtime_error("column '" + column + "' of " + group + " is not numeric");
  Id space(H5Dget_space(ds), H5Sclose);
  hsize_t dims[2] = {0, 1};
  const int rank = H5Sget_simple_extent_ndims(space);
  H5Sget_simple_extent_dims(space, dims, nullptr);
  if (rank == 1) dims[1] = 1;
  *rows = dims[0];
  *cols = dims[1];
  std::vector<double> row_major(dims[0] * dims[1]);
  if (!row_major.empty() && H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, row_major.data()) < 0)
    fail("cannot read '" + column + "' of " + group + " in " + path);
  std::vector<double> out(row_major.size());
  for (std::size_t i = 0; i < dims[0]; ++i)
    for (std::size_t j = 0; j < dims[1]; ++j) out[j * dims[0] + i] = row_major[i * dims[1] + j];
  return out;
}

std::vector<std::string> read_text_column(const std::string& path, const std::string& group, const std::string& column) {
  Id file(open_record(path), H5Fclose);
  Id ds(open_dataset(file, path, group, column), H5Dclose);
  Id type(H5Dget_type(ds), H5Tclose);
  if (H5Tget_class(type) != H5T_STRING || H5Tis_variable_str(type) > 0)
    throw std::runtime_error("column '" + column + "' of " + group + " is not fixed-length text");
  Id space(H5Dget_space(ds), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  const std::size_t size = H5Tget_size(type);
  std::vector<char> buf(static_cast<std::size_t>(n) * size);
  if (n > 0 && H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
    fail("cannot read '" + column + "' of " + group + " in " + path);
  std::vector<std::string> out;
  for (hssize_t i = 0; i < n; ++i) {
    const char* s = buf.data() + static_cast<std::size_t>(i) * size;
    out.emplace_back(s, strnlen(s, size));
  }
  return out;
}

std::string read_root_attribute(const std::string& path, const std::string& name) {
  Id file(open_record(path), H5Fclose);
  if (H5Aexists_by_name(file, "/", name.c_str(), H5P_DEFAULT) <= 0) return "";
  Id attr(H5Aopen_by_name(file, "/", name.c_str(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  Id type(H5Aget_type(attr), H5Tclose);
  const std::size_t size = H5Tget_size(type);
  std::string value(size, '\0');
  if (H5Aread(attr, type, value.data()) < 0) fail("cannot read attribute '" + name + "' of " + path);
  value.resize(strnlen(value.data(), size));
  return value;
}

}  // namespace hil::record
