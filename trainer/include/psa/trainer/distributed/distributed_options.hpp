#pragma once
// Where a data-parallel process finds its peers: world size, rank, rendezvous (a FileStore on a shared
// filesystem or a TCPStore on rank 0's host) and backend. Values come from the command line first, then the
// torchrun/Slurm environment (WORLD_SIZE, RANK, LOCAL_RANK, MASTER_ADDR, MASTER_PORT; SLURM_NTASKS,
// SLURM_PROCID, SLURM_LOCALID as fallbacks), then the single-process defaults. Plain C++: no torch here, so
// tools can parse and print it cheaply.
#include <functional>
#include <optional>
#include <string>

namespace CLI {
class App;
}

namespace psa::trainer {

enum class DistributedBackend { gloo, nccl };

struct DistributedOptions {
  int world_size = 0;             // processes in the job; 0 = from the environment, else 1
  int rank = -1;                  // this process, in [0, world_size); -1 = from the environment, else 0
  int local_rank = -1;            // rank within this node (picks the GPU); -1 = from the environment, else 0
  std::string rendezvous_file;    // FileStore path on a filesystem every rank sees; wins over the TCP store
  std::string master_addr;        // TCPStore host (rank 0's node); empty = $MASTER_ADDR, else 127.0.0.1
  int master_port = 0;            // TCPStore port; 0 = $MASTER_PORT, else 29500 (torchrun's default)
  DistributedBackend backend = DistributedBackend::gloo;  // gloo (CPU tensors) or nccl (CUDA builds only)
  double timeout_s = 300;         // rendezvous and per-collective timeout, s (torch's default is 30 min)
  std::string gloo_interface;     // network interface for Gloo; empty = $GLOO_SOCKET_IFNAME, else by address

  bool distributed() const { return world_size > 1; }
  // "rank 1 of 4 (local 1), gloo, file store /shared/rdzv"
  std::string describe() const;
};

// Looks up an environment variable; empty optional when unset. Tests pass a map instead of the process env.
using EnvLookup = std::function<std::optional<std::string>(const char* name)>;
EnvLookup process_environment();

// Fills every "from the environment" field of `given` and checks the result: world_size >= 1,
// 0 <= rank < world_size, a port in [1, 65535], timeout > 0, and that a multi-process job has a rendezvous
// (world_size > 1 without rendezvous_file uses the master address, which defaults to 127.0.0.1 unless
// SLURM_NNODES says the job spans several nodes). Throws psa::UsageError naming the variable or option and
// its value.
DistributedOptions resolve_distributed_options(DistributedOptions given, const EnvLookup& env = process_environment());

// --world-size, --rank, --local-rank, --rendezvous-file, --master-addr, --master-port, --backend,
// --dist-timeout, --gloo-interface, bound to `options` (resolve them afterwards).
void add_distributed_options(CLI::App& app, DistributedOptions& options);

DistributedBackend parse_distributed_backend(const std::string& name);
const char* backend_name(DistributedBackend backend);

}  // namespace psa::trainer
