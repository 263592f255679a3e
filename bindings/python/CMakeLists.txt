# The ctypes module over libdia; its tests run from ctest.
