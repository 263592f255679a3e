# runtime suites
