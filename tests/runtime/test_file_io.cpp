// runtime/io/file_io.h: whole-file reads (size cap, regular files only) and atomic writes
// (old contents intact on any failure, no temporary left behind, unique temporary names).
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "runtime/io/file_io.h"

namespace fs = std::filesystem;
using dia::io::read_file;
using dia::io::ReadResult;
using dia::io::write_file_atomic;
using dia::io::detail::inject_write_failure;
using dia::io::detail::WriteStep;

namespace {

// A fresh directory per test, removed afterwards.
class FileIo : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string templ = (fs::temp_directory_path() / "dia_file_io_XXXXXX").string();
    ASSERT_NE(::mkdtemp(templ.data()), nullptr) << std::strerror(errno);
    dir_ = templ;
  }
  void TearDown() override {
    inject_write_failure(WriteStep::kNone, 0);
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  // Every entry of the directory but the given file names (temporaries left behind).
  std::vector<std::string> others(const std::vector<std::string>& keep) const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) {
      const std::string n = e.path().filename().string();
      bool kept = false;
      for (const auto& k : keep) kept = kept || n == k;
      if (!kept) out.push_back(n);
    }
    return out;
  }
  fs::path dir_;
};

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

std::string read_error(const std::string& p, uint64_t max, ReadResult want) {
  std::vector<uint8_t> b;
  std::string err;
  EXPECT_EQ(read_file(p, max, &b, &err), want) << p;
  return err;
}

TEST_F(FileIo, WriteThenReadRoundTrip) {
  const std::string p = path("a.bin");
  const std::vector<uint8_t> bytes = {0, 1, 2, 255, 0, 7};
  write_file_atomic(p, bytes);
  EXPECT_EQ(read_file(p, 6), bytes);
  write_file_atomic(p, std::string("text\n"));
  EXPECT_EQ(slurp(p), "text\n");
  write_file_atomic(p, std::string());  // an empty file is a valid file
  EXPECT_TRUE(read_file(p, 0).empty());
  struct stat st {};
  ASSERT_EQ(::stat(p.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);  // not mkstemp's 0600
  EXPECT_TRUE(others({"a.bin"}).empty());
}

TEST_F(FileIo, SizeCapRefusesFromTheSize) {
  const std::string p = path("big.bin");
  write_file_atomic(p, std::string(100, 'x'));
  EXPECT_EQ(read_file(p, 100).size(), 100u);  // exactly at the cap: read
  const std::string err = read_error(p, 99, ReadResult::kTooLarge);
  EXPECT_NE(err.find("'" + p + "' is 100 bytes, more than the 99 allowed"), std::string::npos)
      << err;
  EXPECT_THROW(read_file(p, 99), std::runtime_error);
  // A sparse file far over the cap is refused without reading it.
  const std::string sparse = path("sparse.bin");
  write_file_atomic(sparse, std::string());
  ASSERT_EQ(::truncate(sparse.c_str(), off_t{1} << 40), 0);
  EXPECT_NE(read_error(sparse, 1 << 20, ReadResult::kTooLarge).find("1099511627776 bytes"),
            std::string::npos);
}

TEST_F(FileIo, NonRegularFilesAreRefused) {
  EXPECT_NE(read_error(dir_.string(), 1 << 20, ReadResult::kIoError).find("is not a regular file"),
            std::string::npos);
  // /dev/zero never ends: a reader that did not check the type would fill its cap.
  EXPECT_NE(read_error("/dev/zero", 1 << 20, ReadResult::kIoError)
                .find("'/dev/zero' is not a regular file"),
            std::string::npos);
  // A FIFO with no writer: the open must not block (it would hang this test).
  const std::string fifo = path("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(read_error(fifo, 1 << 20, ReadResult::kIoError).find("is not a regular file"),
            std::string::npos);
}

TEST_F(FileIo, MissingFileNamesPathAndCause) {
  const std::string p = path("absent.bin");
  const std::string err = read_error(p, 1 << 20, ReadResult::kIoError);
  EXPECT_EQ(err, "cannot open '" + p + "': " + std::strerror(ENOENT));
  try {
    read_file(p, 1 << 20);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), err);
  }
}

TEST_F(FileIo, WriteIntoMissingDirectoryFailsCleanly) {
  const std::string p = path("no/such/dir/a.bin");
  try {
    write_file_atomic(p, std::string("x"));
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cannot create a temporary file next to '" + p + "'"), std::string::npos) << m;
    EXPECT_NE(m.find(std::strerror(ENOENT)), std::string::npos) << m;
  }
  EXPECT_TRUE(others({}).empty());
}

// Each step of the write fails in turn (injected): the message names the step and the
// cause, the old file is intact and no temporary is left.
TEST_F(FileIo, FailureAtAnyStepKeepsTheOldFile) {
  const std::string p = path("state.bin");
  const std::string old_text(5000, 'o');
  write_file_atomic(p, old_text);
  const struct {
    WriteStep step;
    const char* what;
  } cases[] = {{WriteStep::kCreate, "cannot create a temporary file"},
               {WriteStep::kWrite, "cannot write"},
               {WriteStep::kFsync, "cannot fsync"},
               {WriteStep::kClose, "cannot close"},
               {WriteStep::kRename, "cannot rename"}};
  for (const auto& c : cases) {
    inject_write_failure(c.step, ENOSPC);
    try {
      write_file_atomic(p, std::string(7000, 'n'));
      ADD_FAILURE() << c.what << ": no exception";
    } catch (const std::runtime_error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(c.what), std::string::npos) << m;
      EXPECT_NE(m.find(std::strerror(ENOSPC)), std::string::npos) << m;
      EXPECT_NE(m.find(p), std::string::npos) << m;
    }
    EXPECT_EQ(slurp(p), old_text) << c.what;
    EXPECT_TRUE(others({"state.bin"}).empty()) << c.what << ": a temporary was left";
  }
  // The injection was one-shot: the next write succeeds.
  write_file_atomic(p, std::string("new"));
  EXPECT_EQ(slurp(p), "new");
}

// A real (not injected) write failure: the file-size limit makes write() fail with EFBIG,
// as a full disk fails it with ENOSPC.
TEST_F(FileIo, RealWriteFailureKeepsTheOldFile) {
  const std::string p = path("demos.bin");
  write_file_atomic(p, std::string("old"));
  rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = saved;
  small.rlim_cur = 4096;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string message;
  try {
    write_file_atomic(p, std::string(1 << 16, 'n'));
  } catch (const std::runtime_error& e) {
    message = e.what();
  }
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &saved), 0);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_NE(message.find(std::string("cannot write '") + p + ".tmp."), std::string::npos)
      << message;
  EXPECT_NE(message.find(std::strerror(EFBIG)), std::string::npos) << message;
  EXPECT_EQ(slurp(p), "old");
  EXPECT_TRUE(others({"demos.bin"}).empty());
}

// The directory fsync is the last step: its failure is reported (the new file is in place
// by then), except EINVAL, which filesystems that cannot fsync a directory return.
TEST_F(FileIo, DirectoryFsyncFailureIsReported) {
  const std::string p = path("latest");
  inject_write_failure(WriteStep::kDirFsync, EIO);
  try {
    write_file_atomic(p, std::string("7\n"));
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cannot fsync the directory of '" + p + "'"), std::string::npos) << m;
    EXPECT_NE(m.find(std::strerror(EIO)), std::string::npos) << m;
  }
  EXPECT_EQ(slurp(p), "7\n");
  EXPECT_TRUE(others({"latest"}).empty());
  inject_write_failure(WriteStep::kDirFsync, EINVAL);
  EXPECT_NO_THROW(write_file_atomic(p, std::string("8\n")));
  EXPECT_EQ(slurp(p), "8\n");
}

// Two writers replacing the same file at once (two runs sharing a log directory, a
// controller and a trainer): with a fixed temporary name one truncates the other's
// half-written temporary, and the result mixes both or a rename fails. Unique names keep
// every write whole.
TEST_F(FileIo, ConcurrentWritersNeverCollide) {
  const std::string p = path("shared.bin");
  const size_t n = 1 << 16;
  std::vector<std::string> errors(2);
  auto writer = [&](char fill, std::string* error) {
    const std::string content(n, fill);
    try {
      for (int i = 0; i < 100; ++i) write_file_atomic(p, content);
    } catch (const std::exception& e) {
      *error = e.what();
    }
  };
  std::thread a(writer, 'a', &errors[0]);
  std::thread b(writer, 'b', &errors[1]);
  a.join();
  b.join();
  EXPECT_EQ(errors[0], "");
  EXPECT_EQ(errors[1], "");
  const std::string final_text = slurp(p);
  ASSERT_EQ(final_text.size(), n);
  EXPECT_TRUE(final_text == std::string(n, 'a') || final_text == std::string(n, 'b'))
      << "the file mixes both writers' bytes";
  EXPECT_TRUE(others({"shared.bin"}).empty());
}

TEST_F(FileIo, BadArgumentsAreRefused) {
  EXPECT_THROW(write_file_atomic("", std::string("x")), std::runtime_error);
  EXPECT_THROW(write_file_atomic(path("a"), nullptr, 3), std::runtime_error);
  EXPECT_NO_THROW(write_file_atomic(path("a"), nullptr, 0));
  EXPECT_TRUE(read_file(path("a"), 0).empty());
}

}  // namespace
