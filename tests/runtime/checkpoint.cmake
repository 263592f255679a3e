# checkpoint suites
