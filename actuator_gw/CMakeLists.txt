# actuator_gw: library + process (not built yet, see README)
