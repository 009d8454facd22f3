#include "record/hdf5.h"

#include <algorithm>
#include <cstring>
#include <mutex>
#include <stdexcept>

namespace cleanarena::record {
namespace {

// HDF5 prints its error stack to stderr by default; errors here are exceptions instead.
void Quiet() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

[[noreturn]] void Fail(const std::string& what) { throw std::runtime_error("hdf5: " + what); }

template <typename T>
hid_t TypeOf();
template <> hid_t TypeOf<float>() { return H5T_NATIVE_FLOAT; }
template <> hid_t TypeOf<double>() { return H5T_NATIVE_DOUBLE; }
template <> hid_t TypeOf<uint8_t>() { return H5T_NATIVE_UINT8; }
template <> hid_t TypeOf<int32_t>() { return H5T_NATIVE_INT32; }
template <> hid_t TypeOf<uint64_t>() { return H5T_NATIVE_UINT64; }

// The stored type's class, size and sign must be T's: a file made elsewhere with other types is
// refused, not converted silently.
template <typename T>
bool SameType(hid_t stored) {
  const hid_t want = TypeOf<T>();
  return H5Tget_class(stored) == H5Tget_class(want) && H5Tget_size(stored) == H5Tget_size(want) &&
         (H5Tget_class(stored) != H5T_INTEGER || H5Tget_sign(stored) == H5Tget_sign(want));
}

}  // namespace

Handle::Handle(hid_t id, Closer close, const std::string& what) : id_(id), close_(close) {
  if (id < 0) Fail(what);
}

Handle::~Handle() {
  if (id_ >= 0 && close_) close_(id_);
}

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    if (id_ >= 0 && close_) close_(id_);
    id_ = o.id_;
    close_ = o.close_;
    o.id_ = -1;
  }
  return *this;
}

Handle CreateFile(const std::string& path) {
  Quiet();
  return Handle(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, "cannot create " + path);
}

Handle OpenFileReadOnly(const std::string& path) {
  Quiet();
  if (H5Fis_hdf5(path.c_str()) <= 0) Fail(path + " is not an HDF5 file");
  return Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "cannot open " + path);
}

Handle CreateGroup(hid_t parent, const std::string& name) {
  return Handle(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                "cannot create group " + name);
}

Handle OpenGroup(hid_t parent, const std::string& name) {
  if (!Exists(parent, name)) Fail("no group " + name);
  return Handle(H5Gopen2(parent, name.c_str(), H5P_DEFAULT), H5Gclose, "cannot open group " + name);
}

bool Exists(hid_t parent, const std::string& path) {
  // each component in turn: H5Lexists fails on a missing intermediate
  size_t at = 0;
  while (true) {
    const size_t slash = path.find('/', at);
    const std::string prefix = path.substr(0, slash);
    if (!prefix.empty() && H5Lexists(parent, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    at = slash + 1;
  }
}

std::vector<std::string> Members(hid_t group) {
  H5G_info_t info;
  if (H5Gget_info(group, &info) < 0) Fail("cannot list a group");
  std::vector<std::string> names;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t size = H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (size < 0) Fail("cannot name a group member");
    std::string name(static_cast<size_t>(size), '\0');
    H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), static_cast<size_t>(size) + 1, H5P_DEFAULT);
    names.push_back(std::move(name));
  }
  return names;
}

template <typename T>
void WriteDataset(hid_t parent, const std::string& name, const std::vector<hsize_t>& dims, const std::vector<T>& data,
                  bool compress) {
  hsize_t count = 1;
  for (hsize_t d : dims) count *= d;
  if (count != data.size()) Fail(name + ": " + std::to_string(data.size()) + " values for a shape of " + std::to_string(count));
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose, name + ": dataspace");
  Handle props(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, name + ": properties");
  // chunked and deflated when it is worth it: a chunk of whole rows of the first axis, about
  // 64 KiB (robomimic reads by episode, then by step)
  if (!dims.empty() && count * sizeof(T) >= 4096 && dims[0] > 0) {
    std::vector<hsize_t> chunk = dims;
    const hsize_t row = count / dims[0] * sizeof(T);
    chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(dims[0], (64 * 1024) / std::max<hsize_t>(row, 1)));
    if (H5Pset_chunk(props.get(), static_cast<int>(chunk.size()), chunk.data()) < 0 ||
        (compress && (H5Pset_shuffle(props.get()) < 0 || H5Pset_deflate(props.get(), 1) < 0))) {
      Fail(name + ": chunking");
    }
  }
  Handle set(H5Dcreate2(parent, name.c_str(), TypeOf<T>(), space.get(), H5P_DEFAULT, props.get(), H5P_DEFAULT), H5Dclose,
             "cannot create dataset " + name);
  if (count > 0 && H5Dwrite(set.get(), TypeOf<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) Fail("cannot write " + name);
}

void WriteStrings(hid_t parent, const std::string& name, const std::vector<std::string>& values) {
  size_t width = 1;
  for (const auto& v : values) width = std::max(width, v.size());
  std::vector<char> buffer(values.size() * width, '\0');
  for (size_t i = 0; i < values.size(); ++i) values[i].copy(&buffer[i * width], width);
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, name + ": type");
  H5Tset_size(type.get(), width);
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  const hsize_t dims[1] = {values.size()};
  Handle space(H5Screate_simple(1, dims, nullptr), H5Sclose, name + ": dataspace");
  Handle set(H5Dcreate2(parent, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose,
             "cannot create dataset " + name);
  if (!values.empty() && H5Dwrite(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) {
    Fail("cannot write " + name);
  }
}

std::vector<hsize_t> Shape(hid_t parent, const std::string& name) {
  if (!Exists(parent, name)) Fail("no dataset " + name);
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "cannot open dataset " + name);
  Handle space(H5Dget_space(set.get()), H5Sclose, name + ": dataspace");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0 || rank > 8) Fail(name + ": rank " + std::to_string(rank));
  std::vector<hsize_t> shape(static_cast<size_t>(rank));
  H5Sget_simple_extent_dims(space.get(), shape.data(), nullptr);
  return shape;
}

template <typename T>
std::vector<T> ReadDataset(hid_t parent, const std::string& name, std::vector<hsize_t>* dims) {
  if (!Exists(parent, name)) Fail("no dataset " + name);
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "cannot open dataset " + name);
  Handle type(H5Dget_type(set.get()), H5Tclose, name + ": type");
  if (!SameType<T>(type.get())) Fail(name + ": stored with another type");
  Handle space(H5Dget_space(set.get()), H5Sclose, name + ": dataspace");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0 || rank > 8) Fail(name + ": rank " + std::to_string(rank));
  std::vector<hsize_t> shape(static_cast<size_t>(rank));
  H5Sget_simple_extent_dims(space.get(), shape.data(), nullptr);
  hsize_t count = 1;
  for (hsize_t d : shape) count *= d;
  for (hsize_t d : shape) {
    if (d > (hsize_t{1} << 30)) Fail(name + ": a dimension of " + std::to_string(d) + " (more than a record holds)");
  }
  if (count * sizeof(T) > (hsize_t{1} << 30)) Fail(name + ": " + std::to_string(count) + " values (more than a record holds)");
  std::vector<T> data(static_cast<size_t>(count));
  if (count > 0 && H5Dread(set.get(), TypeOf<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) Fail("cannot read " + name);
  if (dims) *dims = std::move(shape);
  return data;
}

std::vector<std::string> ReadStrings(hid_t parent, const std::string& name) {
  if (!Exists(parent, name)) Fail("no dataset " + name);
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "cannot open dataset " + name);
  Handle type(H5Dget_type(set.get()), H5Tclose, name + ": type");
  if (H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get()) > 0) Fail(name + ": not fixed-length strings");
  const size_t width = H5Tget_size(type.get());
  Handle space(H5Dget_space(set.get()), H5Sclose, name + ": dataspace");
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0 || width == 0 || width > 4096 || n > (1 << 24)) Fail(name + ": unexpected shape");
  std::vector<char> buffer(static_cast<size_t>(n) * width);
  if (n > 0 && H5Dread(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) Fail("cannot read " + name);
  std::vector<std::string> out;
  for (hssize_t i = 0; i < n; ++i) {
    const char* p = &buffer[static_cast<size_t>(i) * width];
    out.emplace_back(p, strnlen(p, width));
  }
  return out;
}

// String attributes are fixed-length (the string's own size, null-padded): a variable-length
// one lives in the file's global heap, and libhdf5 1.10.8 loops for ever reading a crafted heap
// (found by fuzz/recording_fuzzer), so ReadStringAttribute reads fixed-length ones only.
void WriteAttribute(hid_t object, const std::string& name, const std::string& value) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, name + ": type");
  H5Tset_size(type.get(), std::max<size_t>(1, value.size()));
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, name + ": dataspace");
  Handle attr(H5Acreate2(object, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              "cannot create attribute " + name);
  std::string padded = value;
  padded.resize(std::max<size_t>(1, value.size()), '\0');
  if (H5Awrite(attr.get(), type.get(), padded.data()) < 0) Fail("cannot write attribute " + name);
}




// A scalar number attribute of `type`, and one read back as `type` from a stored one of
// `stored_class` (integer or float).
static void WriteScalar(hid_t object, const std::string& name, hid_t type, const void* value) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, name + ": dataspace");
  Handle attr(H5Acreate2(object, name.c_str(), type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              "cannot create attribute " + name);
  if (H5Awrite(attr.get(), type, value) < 0) Fail("cannot write attribute " + name);
}

static void ReadScalar(hid_t object, const std::string& name, H5T_class_t stored_class, hid_t type, void* value) {
  if (H5Aexists(object, name.c_str()) <= 0) Fail("no attribute " + name);
  Handle attr(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, "cannot open attribute " + name);
  Handle stored(H5Aget_type(attr.get()), H5Tclose, name + ": type");
  if (H5Tget_class(stored.get()) != stored_class) Fail(name + (stored_class == H5T_INTEGER ? ": not an integer" : ": not a number"));
  if (H5Aread(attr.get(), type, value) < 0) Fail("cannot read attribute " + name);
}

void WriteAttribute(hid_t object, const std::string& name, int64_t value) { WriteScalar(object, name, H5T_NATIVE_INT64, &value); }
void WriteAttribute(hid_t object, const std::string& name, double value) { WriteScalar(object, name, H5T_NATIVE_DOUBLE, &value); }

int64_t ReadIntAttribute(hid_t object, const std::string& name) {
  int64_t value = 0;
  ReadScalar(object, name, H5T_INTEGER, H5T_NATIVE_INT64, &value);
  return value;
}

double ReadDoubleAttribute(hid_t object, const std::string& name) {
  double value = 0.0;
  ReadScalar(object, name, H5T_FLOAT, H5T_NATIVE_DOUBLE, &value);
  return value;
}

std::string ReadStringAttribute(hid_t object, const std::string& name) {
  if (H5Aexists(object, name.c_str()) <= 0) Fail("no attribute " + name);
  Handle attr(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, "cannot open attribute " + name);
  Handle stored(H5Aget_type(attr.get()), H5Tclose, name + ": type");
  if (H5Tget_class(stored.get()) != H5T_STRING) Fail(name + ": not a string");
  if (H5Tis_variable_str(stored.get()) != 0) Fail(name + ": a variable-length string (this reader takes fixed-length ones only)");
  Handle space(H5Aget_space(attr.get()), H5Sclose, name + ": dataspace");
  if (H5Sget_simple_extent_type(space.get()) != H5S_SCALAR) Fail(name + ": not a single string");
  const size_t size = H5Tget_size(stored.get());
  constexpr size_t kMaxAttributeBytes = size_t{16} << 20;
  if (size == 0 || size > kMaxAttributeBytes) Fail(name + ": a string of " + std::to_string(size) + " bytes (at most 16 MiB)");
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, name + ": type");
  H5Tset_size(type.get(), size);
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  H5Tset_cset(type.get(), H5Tget_cset(stored.get()));
  std::string value(size, '\0');
  if (H5Aread(attr.get(), type.get(), value.data()) < 0) Fail("cannot read attribute " + name);
  value.resize(strnlen(value.data(), size));
  return value;
}


#define CLEANARENA_HDF5_TYPES(T)                                                                           \
  template void WriteDataset<T>(hid_t, const std::string&, const std::vector<hsize_t>&, const std::vector<T>&, bool); \
  template std::vector<T> ReadDataset<T>(hid_t, const std::string&, std::vector<hsize_t>*);
CLEANARENA_HDF5_TYPES(float)
CLEANARENA_HDF5_TYPES(double)
CLEANARENA_HDF5_TYPES(uint8_t)
CLEANARENA_HDF5_TYPES(int32_t)
CLEANARENA_HDF5_TYPES(uint64_t)
#undef CLEANARENA_HDF5_TYPES

}  // namespace cleanarena::record
