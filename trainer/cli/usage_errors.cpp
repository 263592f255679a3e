#include "trainer/cli/usage_errors.h"

#include <vector>

#include "trainer/config/nearest.h"

namespace dia::cli {
namespace {

std::vector<std::string> command_names(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    names.push_back(sub->get_name());
  return names;
}

std::string join(const std::vector<std::string>& words) {
  std::string s;
  for (const auto& w : words) s += (s.empty() ? "" : ", ") + w;
  return s;
}

// "--episodes", "-q", ... of one app (a command, or the program itself).
std::vector<std::string> option_names(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::Option* o : app.get_options()) {
    for (const auto& n : o->get_lnames()) names.push_back("--" + n);
    for (const auto& n : o->get_snames()) names.push_back("-" + n);
  }
  return names;
}

// "unknown option '--episode' of dia eval (did you mean '--episodes'?)"; `app` is a
// command, or the program itself (then no "of").
std::string unknown_option(const CLI::App& app, const std::string& word) {
  const std::string name = word.substr(0, word.find('='));  // --episodes=3 names --episodes
  return "unknown option '" + name + "'" + (app.get_parent() ? " of dia " + app.get_name() : "") +
         config::did_you_mean(name, option_names(app));
}

}  // namespace

std::string check_command_word(const CLI::App& app, int argc, char** argv) {
  if (argc < 2) return "";
  const std::string word = argv[1];
  const auto commands = command_names(app);
  if (!word.empty() && word[0] == '-') {
    for (const auto& own : option_names(app))
      if (word == own || word.rfind(own + "=", 0) == 0) return "";
    std::string msg = unknown_option(app, word);
    if (msg.find("did you mean") != std::string::npos) return msg;
    // An option of a command, given before the command: say where it goes.
    std::vector<std::string> owners;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
      for (const auto& n : option_names(*sub))
        if (n == word.substr(0, word.find('='))) owners.push_back(sub->get_name());
    if (!owners.empty())
      return msg + ": it is an option of dia " + join(owners) + "; give it after the command";
    return msg + "; the commands are " + join(commands) + " (dia --help)";
  }
  for (const auto& c : commands)
    if (word == c) return "";
  const std::string near = config::did_you_mean(word, commands);
  if (!near.empty()) return "unknown command '" + word + "'" + near;
  return "unknown command '" + word + "'; the commands are " + join(commands) + " (dia --help says what each does)";
}

std::string explain_extras(const CLI::App& app, const CLI::ExtrasError& e) {
  // The command whose parse left the extras: the last one parsed (none: the program).
  const auto parsed = app.get_subcommands();
  const CLI::App& cmd = parsed.empty() ? app : *parsed.back();
  const std::vector<std::string> extras = cmd.remaining();
  std::string msg;
  for (const auto& w : extras)
    if (w.size() > 1 && w[0] == '-' && !(w[1] >= '0' && w[1] <= '9'))
      msg += (msg.empty() ? "" : "; ") + unknown_option(cmd, w);
  if (!msg.empty()) return msg;  // the other words are most likely their values
  std::vector<std::string> quoted;
  for (const auto& w : extras) quoted.push_back("'" + w + "'");
  if (quoted.empty()) return e.what();
  const std::string of = parsed.empty() ? "" : "dia " + cmd.get_name();
  return "unexpected argument" + std::string(quoted.size() > 1 ? "s " : " ") + join(quoted) +
         (of.empty() ? "" : " to " + of + " (" + of + " --help lists what it takes)");
}

std::string explain_missing_command(const CLI::App& app) {
  return "a command is required: " + join(command_names(app)) + " (dia --help says what each does)";
}

}  // namespace dia::cli
