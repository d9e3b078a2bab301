fn main(){use ipc_types::*; use std::mem::{size_of as s, align_of as a};
println!("RegraspStep {} {}", s::<RegraspStep>(), a::<RegraspStep>());
println!("GraspPlan {} {}", s::<GraspPlan>(), a::<GraspPlan>());
println!("FingerCommand {} {}", s::<FingerCommand>(), a::<FingerCommand>());
println!("ControlCommand {} {}", s::<ControlCommand>(), a::<ControlCommand>());
println!("FingerState {} {}", s::<FingerState>(), a::<FingerState>());
println!("PlantState {} {}", s::<PlantState>(), a::<PlantState>());}
