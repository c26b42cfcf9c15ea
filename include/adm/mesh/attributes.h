// Attributes: typed arrays stored inside the mesh, one value per element of a kind
// (vertex, halfedge, edge, face), looked up by name. The mesh keeps them in step with its
// elements through every mutation: a new element gets the attribute's default value (or,
// for the faces an operator splits, a copy of the parent face's value), a deleted element's
// value stays until its slot is reused, garbage_collection() compacts them with the
// elements, and an operator's inverse leaves every surviving element's value untouched, so
// split-then-weld restores all attributes exactly.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <typeinfo>
#include <utility>
#include <vector>

#include "adm/core/check.h"
#include "adm/mesh/handles.h"

namespace adm {

namespace detail {

/// Type-erased storage of one attribute. Only the mesh calls the mutating members.
class AttributeArrayBase {
 public:
  explicit AttributeArrayBase(std::string name) : name_(std::move(name)) {}
  AttributeArrayBase(const AttributeArrayBase&) = default;
  AttributeArrayBase& operator=(const AttributeArrayBase&) = delete;
  virtual ~AttributeArrayBase() = default;

  [[nodiscard]] const std::string& name() const noexcept { return name_; }
  [[nodiscard]] virtual const std::type_info& type() const noexcept = 0;
  [[nodiscard]] virtual std::size_t size() const noexcept = 0;
  [[nodiscard]] virtual std::size_t bytes() const noexcept = 0;
  [[nodiscard]] virtual std::unique_ptr<AttributeArrayBase> clone() const = 0;

  virtual void reserve(std::size_t n) = 0;
  virtual void resize(std::size_t n) = 0;
  virtual void push_default() = 0;
  virtual void reset(std::size_t i) = 0;
  virtual void copy(std::size_t from, std::size_t to) = 0;
  /// Keeps element old_of_new[i] at position i, for i < old_of_new.size(), in storage of
  /// exactly that size.
  virtual void compact(const std::vector<std::uint32_t>& old_of_new) = 0;
  virtual void shrink_to_fit() = 0;

 private:
  std::string name_;
};

template <class T>
class AttributeArray final : public AttributeArrayBase {
  static_assert(!std::is_same_v<T, bool>,
                "std::vector<bool> is bit-packed and has no T&: use std::uint8_t for flags");

 public:
  AttributeArray(std::string name, T default_value)
      : AttributeArrayBase(std::move(name)), default_(std::move(default_value)) {}

  [[nodiscard]] const std::type_info& type() const noexcept override { return typeid(T); }
  [[nodiscard]] std::size_t size() const noexcept override { return data_.size(); }
  [[nodiscard]] std::size_t bytes() const noexcept override { return data_.capacity() * sizeof(T); }
  [[nodiscard]] std::unique_ptr<AttributeArrayBase> clone() const override {
    return std::make_unique<AttributeArray>(*this);
  }
  void reserve(std::size_t n) override { data_.reserve(n); }
  void resize(std::size_t n) override { data_.resize(n, default_); }
  void push_default() override { data_.push_back(default_); }
  void reset(std::size_t i) override { data_[i] = default_; }
  void copy(std::size_t from, std::size_t to) override { data_[to] = data_[from]; }
  void compact(const std::vector<std::uint32_t>& old_of_new) override {
    std::vector<T> out;
    out.reserve(old_of_new.size());
    for (std::uint32_t i : old_of_new) out.push_back(std::move(data_[i]));
    data_ = std::move(out);
  }
  void shrink_to_fit() override { data_.shrink_to_fit(); }

  [[nodiscard]] const T& default_value() const noexcept { return default_; }
  std::vector<T> data_;

 private:
  T default_;
};

/// The attributes of one element kind.
class AttributeSet {
 public:
  AttributeSet() = default;
  AttributeSet(const AttributeSet& other);
  AttributeSet& operator=(const AttributeSet& other);
  AttributeSet(AttributeSet&&) noexcept = default;
  AttributeSet& operator=(AttributeSet&&) noexcept = default;
  ~AttributeSet() = default;

  [[nodiscard]] AttributeArrayBase* find(const std::string& name) const noexcept;
  AttributeArrayBase* add(std::unique_ptr<AttributeArrayBase> array, std::size_t n);
  bool remove(const std::string& name);
  [[nodiscard]] std::vector<std::string> names() const;
  [[nodiscard]] std::size_t count() const noexcept { return arrays_.size(); }
  [[nodiscard]] std::size_t bytes() const noexcept;

  void reserve(std::size_t n) { for (auto& a : arrays_) a->reserve(n); }
  void resize(std::size_t n) { for (auto& a : arrays_) a->resize(n); }
  void push_default() { for (auto& a : arrays_) a->push_default(); }
  /// push_default() on every array but the first `skip` ones.
  void push_default_after(std::size_t skip) {
    for (std::size_t i = skip; i < arrays_.size(); ++i) arrays_[i]->push_default();
  }
  void reset(std::size_t i) { for (auto& a : arrays_) a->reset(i); }
  void copy(std::size_t from, std::size_t to) { for (auto& a : arrays_) a->copy(from, to); }
  void compact(const std::vector<std::uint32_t>& old_of_new) {
    for (auto& a : arrays_) a->compact(old_of_new);
  }
  void shrink_to_fit() { for (auto& a : arrays_) a->shrink_to_fit(); }
  [[nodiscard]] const std::vector<std::unique_ptr<AttributeArrayBase>>& arrays() const noexcept {
    return arrays_;
  }

 private:
  std::vector<std::unique_ptr<AttributeArrayBase>> arrays_;
};

}  // namespace detail

/// A typed view of one attribute: a[h] is the value of element h. It stays valid until the
/// attribute is removed or its mesh is destroyed; copying or moving a Mesh does not move
/// attributes views along (look them up again on the copy).
template <class H, class T>
class Attribute {
 public:
  using value_type = T;
  using handle_type = H;

  Attribute() = default;
  explicit Attribute(detail::AttributeArray<T>* array) noexcept : array_(array) {}

  [[nodiscard]] bool is_valid() const noexcept { return array_ != nullptr; }
  explicit operator bool() const noexcept { return is_valid(); }
  [[nodiscard]] const std::string& name() const { return array_->name(); }

  T& operator[](H h) {
    ADM_ASSERT(h.idx() < array_->data_.size(), "attribute '", array_->name(), "': ", h, " out of range");
    return array_->data_[h.idx()];
  }
  const T& operator[](H h) const {
    ADM_ASSERT(h.idx() < array_->data_.size(), "attribute '", array_->name(), "': ", h, " out of range");
    return array_->data_[h.idx()];
  }
  /// All values, indexed by element index, deleted slots included.
  [[nodiscard]] std::vector<T>& vector() noexcept { return array_->data_; }
  [[nodiscard]] const std::vector<T>& vector() const noexcept { return array_->data_; }

 private:
  detail::AttributeArray<T>* array_ = nullptr;
};

template <class T> using VertexAttribute = Attribute<Vertex, T>;
template <class T> using HalfedgeAttribute = Attribute<Halfedge, T>;
template <class T> using EdgeAttribute = Attribute<Edge, T>;
template <class T> using FaceAttribute = Attribute<Face, T>;

}  // namespace adm
