// What the launcher says about this host: how many of the job's ranks share
// it, and whether they outnumber its CPUs (waits and the barrier adapt).
#pragma once

namespace tw::verbs {

// Ranks of this job on this host, from the launcher (TW_LOCAL_SIZE from
// tw-run, OMPI_COMM_WORLD_LOCAL_SIZE, SLURM_NTASKS_PER_NODE); 0 if unknown.
// Throws tw::Error for a malformed TW_LOCAL_SIZE.
int local_ranks();
// More ranks on this host than CPUs: a waiter that spins delays the peer it
// waits for, and every extra hop costs a scheduler hand-off.
bool oversubscribed();

}  // namespace tw::verbs
