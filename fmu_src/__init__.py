"""Source of the FMU slave (installed as ``phev_cosim._fmu_src``; bundled by ``build-fmu``)."""
