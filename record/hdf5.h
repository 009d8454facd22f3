#pragma once

/// A thin RAII layer over HDF5's C API (Debian's libhdf5, 1.10), for the episode records
/// (docs/recording.md): handles that close themselves, datasets written whole (chunked and
/// deflated when large), string and number attributes, and reads that check the stored type
/// and shape. Errors throw std::runtime_error naming the file and object; HDF5's own error
/// stack printing is switched off.

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <vector>

namespace cleanarena::record {

/// An hid_t closed by its H5*close when the handle goes.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer close, const std::string& what);
  ~Handle();
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }

 private:
  hid_t id_ = -1;
  Closer close_ = nullptr;
};

Handle CreateFile(const std::string& path);  // truncates
Handle OpenFileReadOnly(const std::string& path);
Handle CreateGroup(hid_t parent, const std::string& name);
Handle OpenGroup(hid_t parent, const std::string& name);
bool Exists(hid_t parent, const std::string& path);
/// The names of a group's members, in name order.
std::vector<std::string> Members(hid_t group);

/// A dataset of `dims` (row-major) from `data` (its size the product of dims): chunked by rows
/// of the first axis, and deflated (level 1, after byte shuffling) unless `compress` is false —
/// camera frames, whose sensor noise deflate hardly shrinks (by a fifth) at 27 ms a frame.
template <typename T>
void WriteDataset(hid_t parent, const std::string& name, const std::vector<hsize_t>& dims, const std::vector<T>& data,
                  bool compress = true);
/// Fixed-length strings, one per element (robomimic's filter keys).
void WriteStrings(hid_t parent, const std::string& name, const std::vector<std::string>& values);

/// A dataset's shape, without reading it.
std::vector<hsize_t> Shape(hid_t parent, const std::string& name);
/// A dataset read whole; `dims` receives its shape. Throws when its type is not T's, or when it
/// holds more than 1 GiB (a record's largest, 200 steps of 640×480 frames, is 0.2 GiB).
template <typename T>
std::vector<T> ReadDataset(hid_t parent, const std::string& name, std::vector<hsize_t>* dims = nullptr);
std::vector<std::string> ReadStrings(hid_t parent, const std::string& name);

void WriteAttribute(hid_t object, const std::string& name, const std::string& value);
void WriteAttribute(hid_t object, const std::string& name, int64_t value);
void WriteAttribute(hid_t object, const std::string& name, double value);
std::string ReadStringAttribute(hid_t object, const std::string& name);
int64_t ReadIntAttribute(hid_t object, const std::string& name);
double ReadDoubleAttribute(hid_t object, const std::string& name);

}  // namespace cleanarena::record
