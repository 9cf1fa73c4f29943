# estimator: library + process (not built yet, see README)
