#include "tau/service/canopen_bus.hpp"

#include <bit>
#include <utility>
#include <vector>

#include "tau/canopen/mem_bus.hpp"
#include "tau/fake/runner.hpp"
#include "tau/service/config.hpp"
#include "tau/service/fault_code.hpp"

namespace tau::service {
namespace {

struct FaultName {
  std::uint32_t bit;
  const char* text;
};
// Most specific first: the first present one names the fault.
constexpr FaultName kFaultNames[] = {
    {canopen::kFaultBus, "CAN bus fault (bus-off or repeated TX drops)"},
    {canopen::kFaultHeartbeat, "drive heartbeat lost"},
    {canopen::kFaultRemoteReset, "drive reset unexpectedly (boot-up)"},
    {canopen::kFaultSilent, "drive silent (no TPDO after SYNC)"},
    {canopen::kFaultNmtState, "drive left NMT Operational"},
    {canopen::kFaultConfig, "drive configuration by SDO failed"},
    {canopen::kFaultFollowingError, "drive reports following error"},
    {canopen::kFaultEmcy, "drive sent an emergency (EMCY)"},
    {canopen::kFaultDrive, "drive in CiA 402 Fault"},
    {canopen::kFaultNotFollowing, "drive does not follow the target"},
};

// The fake drives' priority when the loop is real-time: the simulated cell's (tools/cell).
constexpr int kFakeDrivePriority = 30;

}  // namespace

BusChannel::BusChannel(const ServiceConfig& config) {
  if (!canopen::is_mem_bus(config.interface)) {
    channel_ = std::make_unique<canopen::EndpointChannel>(
        canopen::Master::endpoint_config(config.master, config.interface));
    description_ = "SocketCAN interface " + config.interface;
    return;
  }
  auto bus =
      std::make_shared<canopen::MemBus>(config.interface.substr(canopen::kMemBusPrefix.size()));
  std::vector<std::uint8_t> nodes;
  std::string node_list;
  for (const canopen::DriveConfig& d : config.master.drives) {
    nodes.push_back(d.node_id);
    node_list += (node_list.empty() ? "" : ",") + std::to_string(d.node_id);
  }
  fake::RunnerOptions options;  // tau-fake-drive's defaults
  if (config.rt.fifo_priority > 0) options.fifo_priority = kFakeDrivePriority;
  fake_drives_ = std::make_unique<fake::DriveRunner>(bus, std::move(nodes), std::move(options));
  channel_ = std::make_unique<canopen::MemChannel>(bus);
  fake_drives_->start();
  description_ = "in-memory CAN bus '" + bus->name() + "' with in-process fake drives " +
                 node_list + " (their thread: " + fake_drives_->scheduling() + ")";
}

BusChannel::~BusChannel() {
  if (fake_drives_) fake_drives_->stop();
}

void CanopenDriveBus::describe(const canopen::DriveStates& states, std::uint32_t& code,
                               const char*& text) noexcept {
  code = 0;
  text = "";
  for (const FaultName& f : kFaultNames) {
    for (std::size_t i = 0; i < states.count; ++i) {
      const canopen::DriveState& d = states.drives[i];
      if ((d.faults & f.bit) != 0) {
        code = fault_code::drive(d.node_id, static_cast<std::uint32_t>(std::countr_zero(f.bit)),
                                 d.last_emcy_code);
        text = f.text;
        return;
      }
    }
  }
  if (states.bus.fault) {
    code = fault_code::kBus;
    text = kFaultNames[0].text;
  }
}

void CanopenDriveBus::read_feedback(std::int64_t now_ns, loop::DriveFeedback& out) noexcept {
  master_.receive(now_ns);
  master_.snapshot(states_);
  bool valid = states_.count == 3;
  bool recovering = false;
  std::uint8_t sto = 0;
  for (std::size_t i = 0; i < states_.count && i < 3; ++i) {
    const canopen::DriveState& d = states_.drives[i];
    out.theta_rad[i] = d.position_rad;
    out.statusword[i] = d.statusword;
    if (d.sto) sto = static_cast<std::uint8_t>(sto | (1U << i));
    valid = valid && d.position_valid && d.tpdo1_missed_cycles <= max_missed_;
    recovering = recovering || d.reconfiguring || d.resetting;
  }
  out.valid = valid;
  out.enabled = states_.all_enabled;
  out.fault = states_.any_fault;
  out.recovering = recovering;
  out.sto_mask = sto;
  if (out.fault) describe(states_, out.fault_code, out.fault_text);
}

void CanopenDriveBus::write_request(std::int64_t now_ns,
                                    const loop::DriveRequest& request) noexcept {
  canopen::Request r = canopen::Request::kDisable;
  if (request.power_off) {
    r = canopen::Request::kDisableVoltage;  // a category 0 stop
  } else if (request.enable) {
    r = canopen::Request::kEnable;
  }
  master_.request_all(r);  // idempotent; the master keeps its own quick stop while faults latch
  if (request.fault_reset && !fault_reset_requested_) master_.fault_reset_all();
  fault_reset_requested_ = request.fault_reset;
  master_.send(request.theta_rad, now_ns);
}

}  // namespace tau::service
