#include "commands.hpp"

#include "bake_options.hpp"

#include <cmath>
#include <cstdlib>

namespace volskin::app {

void require_finite_numbers(CLI::App& app) {
  const CLI::Validator finite(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        if (end != text.c_str() && !std::isfinite(value)) return "Value " + text + " is not a finite number";
        return {};
      },
      "");
  for (CLI::Option* option : app.get_options())
    if (option->get_type_name().rfind("FLOAT", 0) == 0) option->check(finite);
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) require_finite_numbers(*sub);
}

CLI::App* add_subcommand(CLI::App& app, const std::string& name, const std::string& description,
                         const CommandArguments& arguments, CommandFiles& files) {
  CLI::App* cmd = app.add_subcommand(name, description);
  using Input = CommandArguments::Input;
  if (arguments.input == Input::gltf) cmd->add_option("asset", files.input, "glTF file (.gltf or .glb)")->required();
  if (arguments.input == Input::existing_gltf)
    cmd->add_option("asset", files.input, "Input .glb or .gltf")->required()->check(CLI::ExistingFile);
  if (!arguments.asset_root.empty()) add_asset_root_option(*cmd, files.asset_root, arguments.asset_root);
  if (!arguments.output_help.empty()) cmd->add_option("-o,--output", files.output, arguments.output_help)->required();
  return cmd;
}

} // namespace volskin::app
