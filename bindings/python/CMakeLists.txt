# The ctypes module over libdia (bindings/python/dia/__init__.py): pure Python, nothing to
# compile. Its test (tests/runtime/test_python_binding.py) is registered by
# tests/runtime/checkpoint.cmake, which points PYTHONPATH here and DIA_LIBRARY at libdia.so.
set(DIA_PYTHON_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "Directory holding the dia Python package")
