//! Compile-time check of every exported `fmi2*` / `fmi3*` function against the bindings that
//! `fmi-sys` generates from the official FMI 2.0 and FMI 3.0 headers.
//!
//! Our FMI layers define their own C types (so that a plain build needs no libclang). Here each
//! function item is coerced to a function pointer and mapped type by type (through [`Abi`]) onto
//! the header's type: a differing argument count, argument type, return type or callback
//! signature is a compile error. The struct passed by pointer (`fmi2CallbackFunctions`) is checked
//! field by field and for size and alignment. The list covers every function of the FMI 2.0
//! common and co-simulation interfaces and every function of the FMI 3.0 API; a missing export is
//! a compile error too.
#![allow(non_snake_case)]

use std::ffi::c_void;

/// Maps one of our C types onto the corresponding `fmi-sys` type.
trait Abi {
    type Sys;
}

macro_rules! identical {
    ($($t:ty),*) => { $(impl Abi for $t { type Sys = $t; })* };
}
identical!(
    (),
    f32,
    f64,
    i8,
    u8,
    i16,
    u16,
    i32,
    u32,
    i64,
    u64,
    usize,
    bool,
    c_void
);

impl<T: Abi> Abi for *const T {
    type Sys = *const T::Sys;
}
impl<T: Abi> Abi for *mut T {
    type Sys = *mut T::Sys;
}
impl<T: Abi> Abi for Option<T> {
    type Sys = Option<T::Sys>;
}
impl Abi for acdep::fmi::fmi2::fmi2CallbackFunctions {
    type Sys = fmi_sys::fmi2::fmi2CallbackFunctions;
}

macro_rules! function_pointers {
    ($($($a:ident),*;)*) => {$(
        impl<R: Abi, $($a: Abi),*> Abi for unsafe extern "C" fn($($a),*) -> R {
            type Sys = unsafe extern "C" fn($($a::Sys),*) -> R::Sys;
        }
    )*};
}
function_pointers! {
    ;
    A;
    A, B;
    A, B, C;
    A, B, C, D;
    A, B, C, D, E;
    A, B, C, D, E, F;
    A, B, C, D, E, F, G;
    A, B, C, D, E, F, G, H;
    A, B, C, D, E, F, G, H, I;
    A, B, C, D, E, F, G, H, I, J;
    A, B, C, D, E, F, G, H, I, J, K;
    A, B, C, D, E, F, G, H, I, J, K, L;
}

/// The FMI 2 logger is variadic (`const fmi2String message, ...`).
impl<A: Abi, B: Abi, C: Abi, D: Abi, E: Abi> Abi for unsafe extern "C" fn(A, B, C, D, E, ...) {
    type Sys = unsafe extern "C" fn(A::Sys, B::Sys, C::Sys, D::Sys, E::Sys, ...);
}

/// Compiles only when `F` maps exactly onto the header's function type.
fn check<F: Abi>(_ours: F, _theirs: Option<F::Sys>) {}

/// Compiles only when the two values have the same type.
fn same<T>(_a: &T, _b: &T) {}

#[test]
fn fmi2_callback_struct_matches_the_header() {
    use acdep::fmi::fmi2::fmi2CallbackFunctions as Ours;
    use fmi_sys::fmi2::fmi2CallbackFunctions as Theirs;
    assert_eq!(std::mem::size_of::<Ours>(), std::mem::size_of::<Theirs>());
    assert_eq!(std::mem::align_of::<Ours>(), std::mem::align_of::<Theirs>());
    let ours = Ours {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let theirs = Theirs {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    fn mapped<T: Abi>(_: &T) -> Option<T::Sys> {
        None
    }
    same(&mapped(&ours.logger), &Some(theirs.logger));
    same(&mapped(&ours.allocateMemory), &Some(theirs.allocateMemory));
    same(&mapped(&ours.freeMemory), &Some(theirs.freeMemory));
    same(&mapped(&ours.stepFinished), &Some(theirs.stepFinished));
    same(
        &mapped(&ours.componentEnvironment),
        &Some(theirs.componentEnvironment),
    );
    assert_eq!(
        std::mem::offset_of!(Ours, componentEnvironment),
        std::mem::offset_of!(Theirs, componentEnvironment)
    );
}

#[test]
fn every_fmi2_function_has_the_header_signature() {
    use acdep::fmi::fmi2 as ours;
    use fmi_sys::fmi2 as sys;
    check(
        ours::fmi2GetTypesPlatform as unsafe extern "C" fn() -> _,
        sys::fmi2GetTypesPlatformTYPE::None,
    );
    check(
        ours::fmi2GetVersion as unsafe extern "C" fn() -> _,
        sys::fmi2GetVersionTYPE::None,
    );
    check(
        ours::fmi2SetDebugLogging as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2SetDebugLoggingTYPE::None,
    );
    check(
        ours::fmi2Instantiate as unsafe extern "C" fn(_, _, _, _, _, _, _) -> _,
        sys::fmi2InstantiateTYPE::None,
    );
    check(
        ours::fmi2FreeInstance as unsafe extern "C" fn(_) -> _,
        sys::fmi2FreeInstanceTYPE::None,
    );
    check(
        ours::fmi2SetupExperiment as unsafe extern "C" fn(_, _, _, _, _, _) -> _,
        sys::fmi2SetupExperimentTYPE::None,
    );
    check(
        ours::fmi2EnterInitializationMode as unsafe extern "C" fn(_) -> _,
        sys::fmi2EnterInitializationModeTYPE::None,
    );
    check(
        ours::fmi2ExitInitializationMode as unsafe extern "C" fn(_) -> _,
        sys::fmi2ExitInitializationModeTYPE::None,
    );
    check(
        ours::fmi2Terminate as unsafe extern "C" fn(_) -> _,
        sys::fmi2TerminateTYPE::None,
    );
    check(
        ours::fmi2Reset as unsafe extern "C" fn(_) -> _,
        sys::fmi2ResetTYPE::None,
    );
    check(
        ours::fmi2GetReal as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2GetRealTYPE::None,
    );
    check(
        ours::fmi2GetInteger as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2GetIntegerTYPE::None,
    );
    check(
        ours::fmi2GetBoolean as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2GetBooleanTYPE::None,
    );
    check(
        ours::fmi2GetString as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2GetStringTYPE::None,
    );
    check(
        ours::fmi2SetReal as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2SetRealTYPE::None,
    );
    check(
        ours::fmi2SetInteger as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2SetIntegerTYPE::None,
    );
    check(
        ours::fmi2SetBoolean as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2SetBooleanTYPE::None,
    );
    check(
        ours::fmi2SetString as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2SetStringTYPE::None,
    );
    check(
        ours::fmi2GetFMUstate as unsafe extern "C" fn(_, _) -> _,
        sys::fmi2GetFMUstateTYPE::None,
    );
    check(
        ours::fmi2SetFMUstate as unsafe extern "C" fn(_, _) -> _,
        sys::fmi2SetFMUstateTYPE::None,
    );
    check(
        ours::fmi2FreeFMUstate as unsafe extern "C" fn(_, _) -> _,
        sys::fmi2FreeFMUstateTYPE::None,
    );
    check(
        ours::fmi2SerializedFMUstateSize as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi2SerializedFMUstateSizeTYPE::None,
    );
    check(
        ours::fmi2SerializeFMUstate as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2SerializeFMUstateTYPE::None,
    );
    check(
        ours::fmi2DeSerializeFMUstate as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2DeSerializeFMUstateTYPE::None,
    );
    check(
        ours::fmi2GetDirectionalDerivative as unsafe extern "C" fn(_, _, _, _, _, _, _) -> _,
        sys::fmi2GetDirectionalDerivativeTYPE::None,
    );
    check(
        ours::fmi2SetRealInputDerivatives as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi2SetRealInputDerivativesTYPE::None,
    );
    check(
        ours::fmi2GetRealOutputDerivatives as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi2GetRealOutputDerivativesTYPE::None,
    );
    check(
        ours::fmi2DoStep as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi2DoStepTYPE::None,
    );
    check(
        ours::fmi2CancelStep as unsafe extern "C" fn(_) -> _,
        sys::fmi2CancelStepTYPE::None,
    );
    check(
        ours::fmi2GetStatus as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi2GetStatusTYPE::None,
    );
    check(
        ours::fmi2GetRealStatus as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi2GetRealStatusTYPE::None,
    );
    check(
        ours::fmi2GetIntegerStatus as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi2GetIntegerStatusTYPE::None,
    );
    check(
        ours::fmi2GetBooleanStatus as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi2GetBooleanStatusTYPE::None,
    );
    check(
        ours::fmi2GetStringStatus as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi2GetStringStatusTYPE::None,
    );
}

#[test]
fn every_fmi3_function_has_the_header_signature() {
    use acdep::fmi::fmi3 as ours;
    use fmi_sys::fmi3 as sys;
    check(
        ours::fmi3GetVersion as unsafe extern "C" fn() -> _,
        sys::fmi3GetVersionTYPE::None,
    );
    check(
        ours::fmi3SetDebugLogging as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3SetDebugLoggingTYPE::None,
    );
    check(
        ours::fmi3InstantiateModelExchange as unsafe extern "C" fn(_, _, _, _, _, _, _) -> _,
        sys::fmi3InstantiateModelExchangeTYPE::None,
    );
    check(
        ours::fmi3InstantiateCoSimulation
            as unsafe extern "C" fn(_, _, _, _, _, _, _, _, _, _, _, _) -> _,
        sys::fmi3InstantiateCoSimulationTYPE::None,
    );
    check(
        ours::fmi3InstantiateScheduledExecution
            as unsafe extern "C" fn(_, _, _, _, _, _, _, _, _, _) -> _,
        sys::fmi3InstantiateScheduledExecutionTYPE::None,
    );
    check(
        ours::fmi3FreeInstance as unsafe extern "C" fn(_) -> _,
        sys::fmi3FreeInstanceTYPE::None,
    );
    check(
        ours::fmi3EnterInitializationMode as unsafe extern "C" fn(_, _, _, _, _, _) -> _,
        sys::fmi3EnterInitializationModeTYPE::None,
    );
    check(
        ours::fmi3ExitInitializationMode as unsafe extern "C" fn(_) -> _,
        sys::fmi3ExitInitializationModeTYPE::None,
    );
    check(
        ours::fmi3EnterEventMode as unsafe extern "C" fn(_) -> _,
        sys::fmi3EnterEventModeTYPE::None,
    );
    check(
        ours::fmi3Terminate as unsafe extern "C" fn(_) -> _,
        sys::fmi3TerminateTYPE::None,
    );
    check(
        ours::fmi3Reset as unsafe extern "C" fn(_) -> _,
        sys::fmi3ResetTYPE::None,
    );
    check(
        ours::fmi3GetFloat32 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetFloat32TYPE::None,
    );
    check(
        ours::fmi3GetFloat64 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetFloat64TYPE::None,
    );
    check(
        ours::fmi3GetInt8 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetInt8TYPE::None,
    );
    check(
        ours::fmi3GetUInt8 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetUInt8TYPE::None,
    );
    check(
        ours::fmi3GetInt16 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetInt16TYPE::None,
    );
    check(
        ours::fmi3GetUInt16 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetUInt16TYPE::None,
    );
    check(
        ours::fmi3GetInt32 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetInt32TYPE::None,
    );
    check(
        ours::fmi3GetUInt32 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetUInt32TYPE::None,
    );
    check(
        ours::fmi3GetInt64 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetInt64TYPE::None,
    );
    check(
        ours::fmi3GetUInt64 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetUInt64TYPE::None,
    );
    check(
        ours::fmi3GetBoolean as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetBooleanTYPE::None,
    );
    check(
        ours::fmi3GetString as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetStringTYPE::None,
    );
    check(
        ours::fmi3GetBinary as unsafe extern "C" fn(_, _, _, _, _, _) -> _,
        sys::fmi3GetBinaryTYPE::None,
    );
    check(
        ours::fmi3GetClock as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3GetClockTYPE::None,
    );
    check(
        ours::fmi3SetFloat32 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetFloat32TYPE::None,
    );
    check(
        ours::fmi3SetFloat64 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetFloat64TYPE::None,
    );
    check(
        ours::fmi3SetInt8 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetInt8TYPE::None,
    );
    check(
        ours::fmi3SetUInt8 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetUInt8TYPE::None,
    );
    check(
        ours::fmi3SetInt16 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetInt16TYPE::None,
    );
    check(
        ours::fmi3SetUInt16 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetUInt16TYPE::None,
    );
    check(
        ours::fmi3SetInt32 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetInt32TYPE::None,
    );
    check(
        ours::fmi3SetUInt32 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetUInt32TYPE::None,
    );
    check(
        ours::fmi3SetInt64 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetInt64TYPE::None,
    );
    check(
        ours::fmi3SetUInt64 as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetUInt64TYPE::None,
    );
    check(
        ours::fmi3SetBoolean as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetBooleanTYPE::None,
    );
    check(
        ours::fmi3SetString as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetStringTYPE::None,
    );
    check(
        ours::fmi3SetBinary as unsafe extern "C" fn(_, _, _, _, _, _) -> _,
        sys::fmi3SetBinaryTYPE::None,
    );
    check(
        ours::fmi3SetClock as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3SetClockTYPE::None,
    );
    check(
        ours::fmi3GetNumberOfVariableDependencies as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3GetNumberOfVariableDependenciesTYPE::None,
    );
    check(
        ours::fmi3GetVariableDependencies as unsafe extern "C" fn(_, _, _, _, _, _, _) -> _,
        sys::fmi3GetVariableDependenciesTYPE::None,
    );
    check(
        ours::fmi3GetFMUState as unsafe extern "C" fn(_, _) -> _,
        sys::fmi3GetFMUStateTYPE::None,
    );
    check(
        ours::fmi3SetFMUState as unsafe extern "C" fn(_, _) -> _,
        sys::fmi3SetFMUStateTYPE::None,
    );
    check(
        ours::fmi3FreeFMUState as unsafe extern "C" fn(_, _) -> _,
        sys::fmi3FreeFMUStateTYPE::None,
    );
    check(
        ours::fmi3SerializedFMUStateSize as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3SerializedFMUStateSizeTYPE::None,
    );
    check(
        ours::fmi3SerializeFMUState as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3SerializeFMUStateTYPE::None,
    );
    check(
        ours::fmi3DeserializeFMUState as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3DeserializeFMUStateTYPE::None,
    );
    check(
        ours::fmi3GetDirectionalDerivative as unsafe extern "C" fn(_, _, _, _, _, _, _, _, _) -> _,
        sys::fmi3GetDirectionalDerivativeTYPE::None,
    );
    check(
        ours::fmi3GetAdjointDerivative as unsafe extern "C" fn(_, _, _, _, _, _, _, _, _) -> _,
        sys::fmi3GetAdjointDerivativeTYPE::None,
    );
    check(
        ours::fmi3EnterConfigurationMode as unsafe extern "C" fn(_) -> _,
        sys::fmi3EnterConfigurationModeTYPE::None,
    );
    check(
        ours::fmi3ExitConfigurationMode as unsafe extern "C" fn(_) -> _,
        sys::fmi3ExitConfigurationModeTYPE::None,
    );
    check(
        ours::fmi3GetIntervalDecimal as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetIntervalDecimalTYPE::None,
    );
    check(
        ours::fmi3GetIntervalFraction as unsafe extern "C" fn(_, _, _, _, _, _) -> _,
        sys::fmi3GetIntervalFractionTYPE::None,
    );
    check(
        ours::fmi3GetShiftDecimal as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3GetShiftDecimalTYPE::None,
    );
    check(
        ours::fmi3GetShiftFraction as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3GetShiftFractionTYPE::None,
    );
    check(
        ours::fmi3SetIntervalDecimal as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3SetIntervalDecimalTYPE::None,
    );
    check(
        ours::fmi3SetIntervalFraction as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetIntervalFractionTYPE::None,
    );
    check(
        ours::fmi3SetShiftDecimal as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3SetShiftDecimalTYPE::None,
    );
    check(
        ours::fmi3SetShiftFraction as unsafe extern "C" fn(_, _, _, _, _) -> _,
        sys::fmi3SetShiftFractionTYPE::None,
    );
    check(
        ours::fmi3EvaluateDiscreteStates as unsafe extern "C" fn(_) -> _,
        sys::fmi3EvaluateDiscreteStatesTYPE::None,
    );
    check(
        ours::fmi3UpdateDiscreteStates as unsafe extern "C" fn(_, _, _, _, _, _, _) -> _,
        sys::fmi3UpdateDiscreteStatesTYPE::None,
    );
    check(
        ours::fmi3EnterContinuousTimeMode as unsafe extern "C" fn(_) -> _,
        sys::fmi3EnterContinuousTimeModeTYPE::None,
    );
    check(
        ours::fmi3CompletedIntegratorStep as unsafe extern "C" fn(_, _, _, _) -> _,
        sys::fmi3CompletedIntegratorStepTYPE::None,
    );
    check(
        ours::fmi3SetTime as unsafe extern "C" fn(_, _) -> _,
        sys::fmi3SetTimeTYPE::None,
    );
    check(
        ours::fmi3SetContinuousStates as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3SetContinuousStatesTYPE::None,
    );
    check(
        ours::fmi3GetContinuousStateDerivatives as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3GetContinuousStateDerivativesTYPE::None,
    );
    check(
        ours::fmi3GetEventIndicators as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3GetEventIndicatorsTYPE::None,
    );
    check(
        ours::fmi3GetContinuousStates as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3GetContinuousStatesTYPE::None,
    );
    check(
        ours::fmi3GetNominalsOfContinuousStates as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3GetNominalsOfContinuousStatesTYPE::None,
    );
    check(
        ours::fmi3GetNumberOfEventIndicators as unsafe extern "C" fn(_, _) -> _,
        sys::fmi3GetNumberOfEventIndicatorsTYPE::None,
    );
    check(
        ours::fmi3GetNumberOfContinuousStates as unsafe extern "C" fn(_, _) -> _,
        sys::fmi3GetNumberOfContinuousStatesTYPE::None,
    );
    check(
        ours::fmi3EnterStepMode as unsafe extern "C" fn(_) -> _,
        sys::fmi3EnterStepModeTYPE::None,
    );
    check(
        ours::fmi3GetOutputDerivatives as unsafe extern "C" fn(_, _, _, _, _, _) -> _,
        sys::fmi3GetOutputDerivativesTYPE::None,
    );
    check(
        ours::fmi3DoStep as unsafe extern "C" fn(_, _, _, _, _, _, _, _) -> _,
        sys::fmi3DoStepTYPE::None,
    );
    check(
        ours::fmi3ActivateModelPartition as unsafe extern "C" fn(_, _, _) -> _,
        sys::fmi3ActivateModelPartitionTYPE::None,
    );
}
