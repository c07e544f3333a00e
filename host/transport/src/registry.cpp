#include <time.h>

#include <algorithm>
#include <map>
#include <mutex>
#include <thread>

#include "selftouch/host/error.hpp"
#include "selftouch/transport/transport.hpp"

namespace selftouch::host {

std::int64_t monotonicNowNs() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string uriScheme(std::string_view uri) {
  const auto pos = uri.find("://");
  return pos == std::string_view::npos ? std::string() : std::string(uri.substr(0, pos));
}

std::string uriBody(std::string_view uri) {
  const auto pos = uri.find("://");
  return pos == std::string_view::npos ? std::string(uri) : std::string(uri.substr(pos + 3));
}

UriParts splitUri(std::string_view uri) {
  const std::string body = uriBody(uri);
  UriParts parts;
  const auto q = body.find('?');
  parts.location = body.substr(0, q);
  if (q == std::string::npos) return parts;
  std::string_view rest = std::string_view(body).substr(q + 1);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view item = rest.substr(0, amp);
    rest = amp == std::string_view::npos ? std::string_view() : rest.substr(amp + 1);
    const auto eq = item.find('=');
    if (eq == std::string_view::npos) {
      throw DeviceError("'" + std::string(uri) + "': option '" + std::string(item) +
                        "' needs a value (key=value)");
    }
    parts.options.push_back(UriOption{std::string(item.substr(0, eq)), std::string(item.substr(eq + 1))});
  }
  return parts;
}

bool sleepUntilNs(std::int64_t due_ns, const std::atomic<bool>& stop, std::int64_t slice_ns) {
  for (;;) {
    if (stop.load()) return false;
    const std::int64_t left = due_ns - monotonicNowNs();
    if (left <= 0) return true;
    std::this_thread::sleep_for(std::chrono::nanoseconds(std::min(left, slice_ns)));
  }
}

struct TransportRegistry::Impl {
  struct Entry {
    std::string help;
    TransportFactory factory;
  };
  mutable std::mutex mutex;
  std::map<std::string, Entry> entries;
};

// Built-in schemes of host_transport, registered when the registry is first used (static
// self-registration would be dropped by the linker from a static library).
void registerBuiltinTransports(TransportRegistry& registry);

TransportRegistry::TransportRegistry() : impl_(std::make_shared<Impl>()) {}

TransportRegistry& TransportRegistry::instance() {
  static TransportRegistry* registry = [] {
    auto* r = new TransportRegistry();  // never destroyed: transports may outlive static destruction
    registerBuiltinTransports(*r);
    return r;
  }();
  return *registry;
}

void TransportRegistry::add(const std::string& scheme, const std::string& help, TransportFactory factory) {
  const std::lock_guard lock(impl_->mutex);
  impl_->entries[scheme] = Impl::Entry{help, std::move(factory)};
}

bool TransportRegistry::has(const std::string& scheme) const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->entries.count(scheme) != 0;
}

std::unique_ptr<Transport> TransportRegistry::open(const std::string& uri) const {
  const std::string scheme = uriScheme(uri);
  TransportFactory factory;
  {
    const std::lock_guard lock(impl_->mutex);
    const auto it = impl_->entries.find(scheme);
    if (it == impl_->entries.end()) {
      std::string known;
      for (const auto& [name, entry] : impl_->entries) known += (known.empty() ? "" : ", ") + name + "://";
      throw DeviceError("'" + uri + "': unknown sensor URI scheme" +
                        (scheme.empty() ? std::string(" (expected SCHEME://...)") : " '" + scheme + "'") +
                        "; known: " + known);
    }
    factory = it->second.factory;
  }
  return factory(uri);
}

std::vector<std::string> TransportRegistry::describe() const {
  const std::lock_guard lock(impl_->mutex);
  std::vector<std::string> out;
  for (const auto& [name, entry] : impl_->entries) out.push_back(name + "://" + entry.help);
  return out;
}

}  // namespace selftouch::host
