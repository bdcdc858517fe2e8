# Benchmarks print JSON figures next to a baseline measured in the same run; they never pass/fail on time.
