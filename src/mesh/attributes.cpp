#include "adm/mesh/attributes.h"

#include <algorithm>

namespace adm::detail {

AttributeSet::AttributeSet(const AttributeSet& other) {
  arrays_.reserve(other.arrays_.size());
  for (const auto& a : other.arrays_) arrays_.push_back(a->clone());
}

AttributeSet& AttributeSet::operator=(const AttributeSet& other) {
  if (this != &other) {
    AttributeSet copy(other);
    *this = std::move(copy);
  }
  return *this;
}

AttributeArrayBase* AttributeSet::find(const std::string& name) const noexcept {
  for (const auto& a : arrays_)
    if (a->name() == name) return a.get();
  return nullptr;
}

AttributeArrayBase* AttributeSet::add(std::unique_ptr<AttributeArrayBase> array, std::size_t n) {
  ADM_CHECK(find(array->name()) == nullptr, "attribute '", array->name(), "' already exists");
  array->resize(n);
  arrays_.push_back(std::move(array));
  return arrays_.back().get();
}

bool AttributeSet::remove(const std::string& name) {
  auto it = std::find_if(arrays_.begin(), arrays_.end(), [&](const auto& a) { return a->name() == name; });
  if (it == arrays_.end()) return false;
  arrays_.erase(it);
  return true;
}

std::vector<std::string> AttributeSet::names() const {
  std::vector<std::string> out;
  out.reserve(arrays_.size());
  for (const auto& a : arrays_) out.push_back(a->name());
  return out;
}

std::size_t AttributeSet::bytes() const noexcept {
  std::size_t b = 0;
  for (const auto& a : arrays_) b += a->bytes();
  return b;
}

}  // namespace adm::detail
