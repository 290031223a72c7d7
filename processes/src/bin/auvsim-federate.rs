//! `auvsim-federate --role R`: one federate (an AUV, the ocean, the planner,
//! the wifi or the satellite gate) in its own process over iceoryx2.

fn main() {
    auvsim_ipc::federate_host::process_main();
}
