// Loads a BT.CPP v4 XML file with BT.CPP 4.10's own parser and ticks it with tickOnce(),
// printing after every tick the root status and the root blackboard, one line each.
// Build (see README.md): g++ -std=c++17 -I<BT.CPP>/include btcheck.cpp -L<build> -lbehaviortree_cpp
#include "behaviortree_cpp/bt_factory.h"
#include "tinyxml2.h"
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
using namespace BT;

// With --models, every Action/Condition declared in the file's <TreeNodesModel> (cosearch's
// mission leaves) is registered as a leaf with those ports that returns SUCCESS, so a tree
// exported by cosearch is parsed, verified and instantiated by BT.CPP itself.
static void registerModels(BehaviorTreeFactory& factory, const char* path) {
  tinyxml2::XMLDocument doc;
  doc.LoadFile(path);
  auto* models = doc.RootElement() ? doc.RootElement()->FirstChildElement("TreeNodesModel") : nullptr;
  for (auto* e = models ? models->FirstChildElement() : nullptr; e; e = e->NextSiblingElement()) {
    std::string kind = e->Name();
    if (kind != "Action" && kind != "Condition") continue;
    PortsList ports;
    for (auto* p = e->FirstChildElement(); p; p = p->NextSiblingElement()) {
      std::string tag = p->Name();
      if (tag == "input_port") ports.insert(InputPort<std::string>(p->Attribute("name")));
      if (tag == "output_port") ports.insert(OutputPort<std::string>(p->Attribute("name")));
    }
    auto succeed = [](TreeNode&) { return NodeStatus::SUCCESS; };
    if (kind == "Action") factory.registerSimpleAction(e->Attribute("ID"), succeed, ports);
    else factory.registerSimpleCondition(e->Attribute("ID"), succeed, ports);
  }
}

int main(int argc, char** argv) {
  if (argc < 3) { std::cerr << "usage: btcheck file.xml ticks [--exactly] [--models] [ENUM=value ...]\n"; return 2; }
  BehaviorTreeFactory factory;
  bool exactly = false;
  for (int i = 3; i < argc; i++) {
    std::string arg = argv[i];
    if (arg == "--exactly") { exactly = true; continue; }
    if (arg == "--models") { registerModels(factory, argv[1]); continue; }
    auto eq = arg.find('=');
    factory.registerScriptingEnum(arg.substr(0, eq), std::atoi(arg.substr(eq + 1).c_str()));
  }
  try {
    factory.registerBehaviorTreeFromFile(argv[1]);
    tinyxml2::XMLDocument doc;
    doc.LoadFile(argv[1]);
    const char* main_tree = doc.RootElement()->Attribute("main_tree_to_execute");
    auto tree = factory.createTree(main_tree ? std::string(main_tree) : factory.registeredBehaviorTrees()[0]);
    int ticks = std::atoi(argv[2]);
    std::cout << "loaded " << tree.subtrees.size() << " tree(s), " << [&] {
      size_t n = 0; for (auto& s : tree.subtrees) n += s->nodes.size(); return n; }() << " nodes\n";
    auto bb = tree.rootBlackboard();
    for (int t = 0; t < ticks; t++) {
      NodeStatus s = exactly ? tree.tickExactlyOnce() : tree.tickOnce();
      std::cout << "tick " << t << ": " << toStr(s) << " |";
      std::vector<std::string> names;
      for (auto k : bb->getKeys()) names.emplace_back(k);
      std::sort(names.begin(), names.end());
      for (auto& k : names) {
        auto any = bb->getAnyLocked(k);
        if (!any || any->empty()) { std::cout << " " << k << "=<empty>"; continue; }
        if (any->isString()) std::cout << " " << k << "='" << any->cast<std::string>() << "'";
        else if (any->isNumber()) std::cout << " " << k << "=" << any->cast<double>();
        else std::cout << " " << k << "=<" << demangle(any->type()) << ">";
      }
      std::cout << "\n";
    }
  } catch (std::exception& e) {
    std::cout << "ERROR: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
