fn main() {
    use ipc_types::*;
    use std::mem::{align_of as a, size_of as s};
    println!("RegraspStep {} {}", s::<RegraspStep>(), a::<RegraspStep>());
    println!("GraspPlan {} {}", s::<GraspPlan>(), a::<GraspPlan>());
    println!(
        "FingerCommand {} {}",
        s::<FingerCommand>(),
        a::<FingerCommand>()
    );
    println!(
        "ControlCommand {} {}",
        s::<ControlCommand>(),
        a::<ControlCommand>()
    );
    println!("FingerState {} {}", s::<FingerState>(), a::<FingerState>());
    println!("PlantState {} {}", s::<PlantState>(), a::<PlantState>());
}
