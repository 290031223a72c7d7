//! The ocean federate process: one federate over iceoryx2 (see auvsim::ipc::federate_host).

fn main() {
    auvsim::ipc::federate_host::process_main();
}
