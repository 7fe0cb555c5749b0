# verbs/job/: the job (tilewire::job): who the ranks are and how they meet
# (Bootstrap over TCP or a launcher's collectives, the root's address from
# PMIx or Slurm, Liveness), the endpoint rendezvous and the all-pairs Mesh.
tw_add_layer(job
  SOURCES src/bootstrap.cpp src/liveness.cpp src/launcher_root.cpp src/rendezvous.cpp src/mesh.cpp
  PUBLIC_DEPS tilewire::verbs)
# PMIx (libpmix-dev): the bootstrap root's address under mpirun and
# srun --mpi=pmix without TW_ROOT (src/launcher_root.cpp).
if(TW_WITH_PMIX)
  target_compile_definitions(tw_job PRIVATE TW_HAVE_PMIX)
  target_link_libraries(tw_job PRIVATE PkgConfig::PMIX)
endif()
