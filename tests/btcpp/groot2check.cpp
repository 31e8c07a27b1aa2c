// Reference bytes of BehaviorTree.CPP 4.10's Groot2Publisher and FileLogger2.
//
//   groot2check TREE.xml OUTDIR TICKS PORT [--models] [--hook NODE_NAME] [ENUM=value ...]
//
// Loads TREE.xml with BT.CPP's own parser, attaches a BT::Groot2Publisher on PORT (it binds
// PORT and PORT+1) and a BT::FileLogger2 writing OUTDIR/NAME.btlog, then plays the Groot2
// client over ZeroMQ (libzmq C API, a REQ socket on tcp://127.0.0.1:PORT and a SUB socket on
// PORT+1) and writes what BT.CPP replies, byte for byte, into OUTDIR. NAME is TREE.xml's
// base name without ".xml". Every file is described in README.md ("Groot2 reference bytes").
//
//   --models          register every Action/Condition of the file's <TreeNodesModel> as a
//                     leaf with those ports that returns SUCCESS (cosearch's mission leaves)
//   --hook NODE_NAME  after the plain run, insert a REPLACE hook (desired FAILURE) on the node
//                     whose name() is NODE_NAME, tick again, then remove it
//   ENUM=value        a scripting enum, as for btcheck (LEFT=1 RIGHT=2)
//
// Request unique_ids are deterministic: 0x12345600 + n for the n-th request (n from 1).
#include "behaviortree_cpp/bt_factory.h"
#include "behaviortree_cpp/contrib/json.hpp"
#include "behaviortree_cpp/loggers/bt_file_logger_v2.h"
#include "behaviortree_cpp/loggers/groot2_publisher.h"
#include "tinyxml2.h"
#include <zmq.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using Frames = std::vector<std::string>;

namespace {

std::string hex(const std::string& bytes) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  out.reserve(bytes.size() * 2);
  for (unsigned char c : bytes) {
    out.push_back(digits[c >> 4]);
    out.push_back(digits[c & 15]);
  }
  return out;
}

// Each frame prefixed by its length, a 4-byte little-endian unsigned integer.
std::string lengthPrefixed(const Frames& frames) {
  std::string out;
  for (const auto& f : frames) {
    uint32_t n = static_cast<uint32_t>(f.size());
    for (int i = 0; i < 4; i++) out.push_back(static_cast<char>((n >> (8 * i)) & 0xff));
    out += f;
  }
  return out;
}

void writeFile(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("cannot write " + path);
}

[[noreturn]] void die(const std::string& msg) {
  std::cerr << "groot2check: " << msg << "\n";
  std::exit(1);
}

// The Groot2 side: one REQ socket, a request is a header frame (+ an optional body frame).
class Client {
 public:
  Client(unsigned port) {
    ctx_ = zmq_ctx_new();
    req_ = zmq_socket(ctx_, ZMQ_REQ);
    sub_ = zmq_socket(ctx_, ZMQ_SUB);
    int timeout = 2000, linger = 0;
    for (void* s : {req_, sub_}) {
      zmq_setsockopt(s, ZMQ_RCVTIMEO, &timeout, sizeof timeout);
      zmq_setsockopt(s, ZMQ_SNDTIMEO, &timeout, sizeof timeout);
      zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    }
    zmq_setsockopt(sub_, ZMQ_SUBSCRIBE, "", 0);
    std::string req_addr = "tcp://127.0.0.1:" + std::to_string(port);
    std::string sub_addr = "tcp://127.0.0.1:" + std::to_string(port + 1);
    if (zmq_connect(req_, req_addr.c_str()) != 0) die("connect " + req_addr);
    if (zmq_connect(sub_, sub_addr.c_str()) != 0) die("connect " + sub_addr);
  }
  ~Client() {
    zmq_close(req_);
    zmq_close(sub_);
    zmq_ctx_term(ctx_);
  }

  // Header as Groot2 sends it: protocol (1 byte, 2), type (1 byte), unique_id (uint32 LE).
  static std::string header(char type, uint32_t unique_id) {
    std::string h;
    h.push_back(2);
    h.push_back(type);
    for (int i = 0; i < 4; i++) h.push_back(static_cast<char>((unique_id >> (8 * i)) & 0xff));
    return h;
  }

  Frames request(const Frames& parts) {
    for (size_t i = 0; i < parts.size(); i++) {
      int flags = i + 1 < parts.size() ? ZMQ_SNDMORE : 0;
      if (zmq_send(req_, parts[i].data(), parts[i].size(), flags) < 0)
        die(std::string("send: ") + zmq_strerror(zmq_errno()));
    }
    return receive(req_, "reply");
  }

  // Messages published on PORT+1 (BREAKPOINT_REACHED), waiting up to wait_ms for the first.
  std::vector<Frames> published(int wait_ms) {
    std::vector<Frames> out;
    zmq_pollitem_t item{sub_, 0, ZMQ_POLLIN, 0};
    while (zmq_poll(&item, 1, out.empty() ? wait_ms : 50) > 0 && (item.revents & ZMQ_POLLIN))
      out.push_back(receive(sub_, "published message"));
    return out;
  }

 private:
  static Frames receive(void* socket, const char* what) {
    Frames frames;
    int more = 1;
    while (more) {
      zmq_msg_t msg;
      zmq_msg_init(&msg);
      if (zmq_msg_recv(&msg, socket, 0) < 0)
        die(std::string("no ") + what + ": " + zmq_strerror(zmq_errno()));
      frames.emplace_back(static_cast<const char*>(zmq_msg_data(&msg)), zmq_msg_size(&msg));
      more = zmq_msg_more(&msg);
      zmq_msg_close(&msg);
    }
    return frames;
  }

  void* ctx_ = nullptr;
  void* req_ = nullptr;
  void* sub_ = nullptr;
};

// Every Action/Condition of the file's <TreeNodesModel>: a leaf with those ports that succeeds.
void registerModelLeaves(BT::BehaviorTreeFactory& factory, const tinyxml2::XMLElement* root) {
  const tinyxml2::XMLElement* models = root->FirstChildElement("TreeNodesModel");
  if (!models) return;
  for (auto* model = models->FirstChildElement(); model; model = model->NextSiblingElement()) {
    const std::string kind = model->Name();
    const char* id = model->Attribute("ID");
    if (!id || (kind != "Action" && kind != "Condition")) continue;
    BT::PortsList ports;
    for (auto* port = model->FirstChildElement(); port; port = port->NextSiblingElement()) {
      const std::string tag = port->Name();
      const char* name = port->Attribute("name");
      if (!name) continue;
      if (tag == "input_port") ports.insert(BT::InputPort<std::string>(name));
      else if (tag == "output_port") ports.insert(BT::OutputPort<std::string>(name));
      else if (tag == "inout_port") ports.insert(BT::BidirectionalPort<std::string>(name));
    }
    auto succeed = [](BT::TreeNode&) { return BT::NodeStatus::SUCCESS; };
    if (kind == "Action") factory.registerSimpleAction(id, succeed, ports);
    else factory.registerSimpleCondition(id, succeed, ports);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::cerr << "usage: groot2check TREE.xml OUTDIR TICKS PORT [--models] [--hook NODE_NAME]"
                 " [ENUM=value ...]\n";
    return 2;
  }
  const std::string tree_path = argv[1];
  const std::string outdir = argv[2];
  const int ticks = std::atoi(argv[3]);
  const unsigned port = static_cast<unsigned>(std::atoi(argv[4]));
  std::string name = tree_path.substr(tree_path.find_last_of('/') + 1);
  if (name.size() > 4 && name.compare(name.size() - 4, 4, ".xml") == 0) name.resize(name.size() - 4);
  const std::string out = outdir + "/" + name;

  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(tree_path.c_str()) != tinyxml2::XML_SUCCESS || !doc.RootElement())
    die("cannot read " + tree_path);

  BT::BehaviorTreeFactory factory;
  std::string hook_name;
  for (int i = 5; i < argc; i++) {
    const std::string arg = argv[i];
    if (arg == "--models") { registerModelLeaves(factory, doc.RootElement()); continue; }
    if (arg == "--hook" && i + 1 < argc) { hook_name = argv[++i]; continue; }
    auto eq = arg.find('=');
    if (eq == std::string::npos) die("unknown argument " + arg);
    factory.registerScriptingEnum(arg.substr(0, eq), std::atoi(arg.substr(eq + 1).c_str()));
  }

  std::string main_tree;
  if (const char* m = doc.RootElement()->Attribute("main_tree_to_execute")) main_tree = m;
  else if (auto* first = doc.RootElement()->FirstChildElement("BehaviorTree")) main_tree = first->Attribute("ID");

  std::unique_ptr<BT::Tree> tree;
  try {
    factory.registerBehaviorTreeFromFile(tree_path);
    tree = std::make_unique<BT::Tree>(factory.createTree(main_tree));
  } catch (std::exception& e) {
    die(std::string("BT.CPP refused the tree: ") + e.what());
  }

  // The blackboard names Groot2 asks for: the publisher's key of each subtree.
  std::string bb_names;
  for (const auto& sub : tree->subtrees) {
    if (!bb_names.empty()) bb_names += ";";
    bb_names += sub->instance_name.empty() ? sub->tree_ID : sub->instance_name;
  }

  uint16_t hook_uid = 0;
  if (!hook_name.empty()) {
    bool found = false;
    for (const auto& sub : tree->subtrees)
      for (const auto& node : sub->nodes)
        if (!found && node->name() == hook_name) { hook_uid = node->UID(); found = true; }
    if (!found) die("no node named " + hook_name);
  }

  {
    auto logger = std::make_unique<BT::FileLogger2>(*tree, out + ".btlog");
    auto publisher = std::make_unique<BT::Groot2Publisher>(*tree, port);
    Client client(port);

    uint32_t request_count = 0;
    std::ostringstream requests;  // requests.txt
    std::set<std::string> logged;
    // Sends one request; the first of each kind is logged in requests.txt.
    auto ask = [&](char type, const std::string& label, const Frames& body) {
      const std::string head = Client::header(type, 0x12345600u + ++request_count);
      Frames parts{head};
      parts.insert(parts.end(), body.begin(), body.end());
      Frames reply = client.request(parts);
      if (!logged.count(label)) {
        logged.insert(label);
        requests << label << " " << hex(head) << " " << hex(reply.at(0)) << " " << reply.size();
        for (size_t i = 1; i < reply.size(); i++)
          requests << " " << (reply.at(0) == "error" ? reply[i] : std::to_string(reply[i].size()));
        requests << "\n";
      }
      return reply;
    };
    auto body = [](const Frames& reply) {
      if (reply.size() < 2) die("reply without a body frame");
      return reply[1];
    };
    // STATUS before the first tick, then after each tick; stops when the root completes.
    auto run = [&](const std::string& path) {
      std::ostringstream lines;
      lines << 0 << " " << hex(body(ask('S', "S", {}))) << "\n";
      for (int t = 1; t <= ticks; t++) {
        BT::NodeStatus s;
        try {
          s = tree->tickOnce();
        } catch (std::exception& e) {  // a stand-in leaf left a port empty, say
          std::string what = e.what();
          for (auto& c : what) if (c == '\n') c = ' ';
          lines << "# tick " << t << " threw: " << what << "\n";
          std::cerr << "groot2check: tick " << t << " threw: " << what << "\n";
          break;
        }
        lines << t << " " << hex(body(ask('S', "S", {}))) << "\n";
        if (s == BT::NodeStatus::SUCCESS || s == BT::NodeStatus::FAILURE) break;
      }
      writeFile(path, lines.str());
    };

    // SUB sockets miss what is published before they are connected: give it time.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));

    Frames fulltree = ask('T', "T", {});
    writeFile(out + ".fulltree.bin", lengthPrefixed(fulltree));
    writeFile(out + ".fulltree.xml", body(fulltree));

    run(out + ".status.txt");

    Frames bb = ask('B', "B", {bb_names});
    writeFile(out + ".blackboard.bin", lengthPrefixed(bb));
    writeFile(out + ".blackboard.json",
              nlohmann::json::from_msgpack(body(bb)).dump(2) + "\n");

    if (!hook_name.empty()) {
      const std::string hook = "{\"enabled\":true,\"uid\":" + std::to_string(hook_uid) +
                               ",\"mode\":1,\"once\":false,\"desired_status\":\"FAILURE\","
                               "\"position\":0}";
      writeFile(out + ".hook_insert.json", hook + "\n");
      ask('I', "I", {hook});
      writeFile(out + ".hooks_dump.json", body(ask('D', "D", {})) + "\n");

      // record the transitions Groot2 would fetch, over the hooked run
      ask('r', "r_start", {"start"});
      run(out + ".status_hooked.txt");
      Frames transitions = ask('t', "t", {});
      ask('r', "r_stop", {"stop"});
      {
        std::ostringstream lines;
        const std::string tr = body(transitions);
        for (size_t i = 0; i + 9 <= tr.size(); i += 9) {
          unsigned uid = static_cast<unsigned char>(tr[i + 6]) |
                         (static_cast<unsigned char>(tr[i + 7]) << 8);
          lines << uid << " " << static_cast<int>(static_cast<unsigned char>(tr[i + 8])) << " "
                << hex(tr.substr(i, 9)) << "\n";
        }
        writeFile(out + ".transitions.txt", lines.str());
      }
      {
        std::ostringstream lines;
        for (const auto& msg : client.published(1000)) {
          lines << hex(msg.at(0));
          for (size_t i = 1; i < msg.size(); i++) lines << " " << msg[i];
          lines << "\n";
        }
        writeFile(out + ".published.txt", lines.str());
      }
      Frames bb_hooked = ask('B', "B", {bb_names});
      writeFile(out + ".blackboard_hooked.json",
                nlohmann::json::from_msgpack(body(bb_hooked)).dump(2) + "\n");

      const std::string where = "{\"uid\":" + std::to_string(hook_uid) + ",\"position\":0}";
      ask('R', "R", {where});
      writeFile(out + ".hooks_dump_after_remove.json", body(ask('D', "D", {})) + "\n");
      // error replies: a hook that is not there, an unknown request type
      ask('R', "R_missing", {where});
      ask('Z', "Z_unknown", {});
      {  // a header one byte short: BT.CPP answers before reading the type
        Frames reply = client.request({Client::header('S', 0x12345600u + ++request_count).substr(0, 5)});
        requests << "short_header " << hex(Client::header('S', 0x12345600u + request_count).substr(0, 5))
                 << " " << hex(reply.at(0)) << " " << reply.size();
        for (size_t i = 1; i < reply.size(); i++) requests << " " << reply[i];
        requests << "\n";
      }
    }
    // only the hook run sends every request type; it alone writes requests.txt
    if (!hook_name.empty()) writeFile(outdir + "/requests.txt", requests.str());
    publisher.reset();
    logger.reset();
  }
  tree.reset();
  return 0;
}
