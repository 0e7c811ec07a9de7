#include "psa/trainer/distributed/distributed_options.hpp"

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cstdlib>
#include <sstream>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

// Integer value of an environment variable; throws naming it when it is not a whole number.
std::optional<long> env_integer(const EnvLookup& env, const char* name) {
  const std::optional<std::string> text = env(name);
  if (!text || text->empty()) return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const long value = std::strtol(text->c_str(), &end, 10);
  if (errno != 0 || end == text->c_str() || *end != '\0')
    throw UsageError(std::string("environment variable ") + name + "='" + *text + "' is not an integer");
  return value;
}

// The first of `names` that is set, with the name it came from.
std::optional<std::pair<long, const char*>> first_integer(const EnvLookup& env, std::initializer_list<const char*> names) {
  for (const char* n : names)
    if (auto v = env_integer(env, n)) return std::make_pair(*v, n);
  return std::nullopt;
}

}  // namespace

std::string DistributedOptions::describe() const {
  std::ostringstream s;
  s << "rank " << rank << " of " << world_size << " (local " << local_rank << "), " << backend_name(backend);
  if (world_size > 1) {
    if (!rendezvous_file.empty())
      s << ", file store " << rendezvous_file;
    else
      s << ", tcp store " << master_addr << ":" << master_port;
  }
  return s.str();
}

EnvLookup process_environment() {
  return [](const char* name) -> std::optional<std::string> {
    const char* v = std::getenv(name);
    if (v == nullptr) return std::nullopt;
    return std::string(v);
  };
}

DistributedOptions resolve_distributed_options(DistributedOptions o, const EnvLookup& env) {
  std::string world_source = "--world-size", rank_source = "--rank";
  if (o.world_size == 0) {
    if (auto v = first_integer(env, {"WORLD_SIZE", "SLURM_NTASKS"})) {
      o.world_size = static_cast<int>(v->first);
      world_source = v->second;
    } else {
      o.world_size = 1;
    }
  }
  if (o.world_size < 1) throw UsageError(world_source + " must be >= 1, got " + std::to_string(o.world_size));
  if (o.rank < 0) {
    if (auto v = first_integer(env, {"RANK", "SLURM_PROCID"})) {
      o.rank = static_cast<int>(v->first);
      rank_source = v->second;
    } else {
      o.rank = 0;
    }
  }
  if (o.rank < 0 || o.rank >= o.world_size)
    throw UsageError(rank_source + " must lie in [0, " + std::to_string(o.world_size) + ") for world size " +
                     std::to_string(o.world_size) + " (" + world_source + "), got " + std::to_string(o.rank));
  if (o.local_rank < 0) {
    if (auto v = first_integer(env, {"LOCAL_RANK", "SLURM_LOCALID"}))
      o.local_rank = static_cast<int>(v->first);
    else
      o.local_rank = o.world_size > 1 ? o.rank : 0;
  }
  if (o.local_rank < 0) throw UsageError("LOCAL_RANK must be >= 0, got " + std::to_string(o.local_rank));
  if (o.master_addr.empty()) {
    if (auto v = env("MASTER_ADDR"); v && !v->empty()) {
      o.master_addr = *v;
    } else {
      const std::optional<long> nodes = env_integer(env, "SLURM_NNODES");
      if (o.world_size > 1 && o.rendezvous_file.empty() && nodes && *nodes > 1)
        throw UsageError("the job spans " + std::to_string(*nodes) +
                         " nodes (SLURM_NNODES) but no rendezvous is given: set MASTER_ADDR (e.g. the first host of "
                         "$SLURM_JOB_NODELIST), --master-addr or --rendezvous-file");
      o.master_addr = "127.0.0.1";
    }
  }
  if (o.master_port == 0) {
    const std::optional<long> p = env_integer(env, "MASTER_PORT");
    if (p && (*p < 1 || *p > 65535)) throw UsageError("MASTER_PORT must lie in [1, 65535], got " + std::to_string(*p));
    o.master_port = p ? static_cast<int>(*p) : 29500;
  }
  if (o.master_port < 1 || o.master_port > 65535)
    throw UsageError("--master-port must lie in [1, 65535], got " + std::to_string(o.master_port));
  if (!(o.timeout_s > 0)) throw UsageError("--dist-timeout must be > 0 s, got " + std::to_string(o.timeout_s));
  if (o.gloo_interface.empty())
    if (auto v = env("GLOO_SOCKET_IFNAME")) o.gloo_interface = *v;
  return o;
}

DistributedBackend parse_distributed_backend(const std::string& name) {
  if (name == "gloo") return DistributedBackend::gloo;
  if (name == "nccl") return DistributedBackend::nccl;
  throw UsageError("unknown distributed backend '" + name + "' (choices: gloo, nccl)");
}

const char* backend_name(DistributedBackend backend) { return backend == DistributedBackend::nccl ? "nccl" : "gloo"; }

void add_distributed_options(CLI::App& app, DistributedOptions& o) {
  const std::string group = "Data parallel (docs/distributed.md)";
  app.add_option("--world-size", o.world_size, "Processes in the job (default $WORLD_SIZE, $SLURM_NTASKS, else 1)")->group(group);
  app.add_option("--rank", o.rank, "This process's rank (default $RANK, $SLURM_PROCID, else 0)")->group(group);
  app.add_option("--local-rank", o.local_rank, "Rank within the node, picks the GPU (default $LOCAL_RANK, $SLURM_LOCALID)")->group(group);
  app.add_option("--rendezvous-file", o.rendezvous_file, "FileStore rendezvous: a new file path every rank sees (shared filesystem)")->group(group);
  app.add_option("--master-addr", o.master_addr, "TCPStore host, rank 0's node (default $MASTER_ADDR, else 127.0.0.1)")->group(group);
  app.add_option("--master-port", o.master_port, "TCPStore port (default $MASTER_PORT, else 29500)")->group(group);
  app.add_option_function<std::string>(
         "--backend", [&o](const std::string& name) { o.backend = parse_distributed_backend(name); },
         "Collective backend: gloo (CPU) or nccl (CUDA builds)")
      ->check(CLI::IsMember({"gloo", "nccl"}))
      ->group(group);
  app.add_option("--dist-timeout", o.timeout_s, "Rendezvous and collective timeout, s")->group(group);
  app.add_option("--gloo-interface", o.gloo_interface, "Network interface for Gloo (default $GLOO_SOCKET_IFNAME)")->group(group);
}

}  // namespace psa::trainer
