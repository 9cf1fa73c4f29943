# plant_sim: library + process (not built yet, see README)
