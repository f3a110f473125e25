//! The assembled shader against the Rust side, without a GPU adapter: naga (the version wgpu
//! uses) parses and validates `fewha_gpu::shader::SOURCE`; its entry points are the kernel
//! list; each entry point reads the argument struct its kernel is declared with, and no other;
//! and the generated constants, bindings and argument structs hold the values of
//! `fewha_gpu::abi`. A change on one side that the other does not follow fails here even on a
//! machine with no GPU.

use std::collections::BTreeSet;

use fewha_gpu::abi::{self, Kernel};
use fewha_gpu::shader::SOURCE;
use naga::valid::{Capabilities, ModuleInfo, ValidationFlags, Validator};

fn module() -> (naga::Module, ModuleInfo) {
    let module = match naga::front::wgsl::parse_str(SOURCE) {
        Ok(module) => module,
        Err(e) => panic!("the shader does not parse:\n{}", e.emit_to_string(SOURCE)),
    };
    let info = match Validator::new(ValidationFlags::all(), Capabilities::empty()).validate(&module) {
        Ok(info) => info,
        Err(e) => panic!("the shader does not validate:\n{}", e.emit_to_string(SOURCE)),
    };
    (module, info)
}

fn global<'m>(module: &'m naga::Module, name: &str) -> (naga::Handle<naga::GlobalVariable>, &'m naga::GlobalVariable) {
    module
        .global_variables
        .iter()
        .find(|(_, v)| v.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("the shader declares no variable `{name}`"))
}

#[test]
fn the_entry_points_are_the_kernel_list() {
    let (module, _) = module();
    let shader: Vec<&str> = module.entry_points.iter().map(|e| e.name.as_str()).collect();
    let rust: BTreeSet<&str> = Kernel::ALL.iter().map(|k| k.entry()).collect();
    assert_eq!(rust.len(), Kernel::ALL.len(), "two kernels share an entry point");
    assert_eq!(shader.iter().copied().collect::<BTreeSet<_>>(), rust, "entry points of the shader against Kernel::ALL");
    assert_eq!(shader.len(), rust.len());
    for e in &module.entry_points {
        assert_eq!(e.stage, naga::ShaderStage::Compute, "{}", e.name);
        // The dispatch list counts workgroups of GROUP (element-wise), BLOCK (reductions) or one
        // thread.
        let sizes = [[abi::GROUP, 1, 1], [abi::BLOCK, 1, 1], [1, 1, 1]];
        assert!(sizes.contains(&e.workgroup_size), "{}: workgroup size {:?}", e.name, e.workgroup_size);
    }
}

#[test]
fn every_entry_point_reads_its_own_argument_struct_only() {
    let (module, info) = module();
    let args_binding = naga::ResourceBinding { group: 0, binding: abi::binding::ARGS };
    for (i, e) in module.entry_points.iter().enumerate() {
        let kernel = Kernel::ALL.iter().find(|k| k.entry() == e.name).expect("a kernel");
        let uses = info.get_entry_point(i);
        let read: Vec<&str> = module
            .global_variables
            .iter()
            .filter(|(h, v)| v.binding == Some(args_binding) && !uses[*h].is_empty())
            .filter_map(|(_, v)| v.name.as_deref())
            .collect();
        let layout = abi::ARGS.iter().find(|a| a.name == kernel.args()).expect("declared");
        assert_eq!(read, [layout.var().as_str()], "{}: argument variables read", e.name);
    }
}

#[test]
fn the_constants_hold_the_rust_values() {
    let (module, _) = module();
    let expected = abi::constants();
    assert!(expected.len() > 60, "{} constants", expected.len());
    for (name, value) in &expected {
        let (_, constant) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("the shader declares no constant {name}"));
        match module.global_expressions[constant.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => assert_eq!(v, *value, "{name}"),
            ref other => panic!("{name}: not a u32 literal: {other:?}"),
        }
    }
    // Spot checks against the Rust modules the packing uses.
    let find = |name: &str| expected.iter().find(|(n, _)| n == name).map(|&(_, v)| v as usize);
    assert_eq!(find("PR_ADJ_IN"), Some(abi::pair::ADJ_IN));
    assert_eq!(find("WR_NOISE_BLOCKS"), Some(abi::wfs::NOISE_BLOCKS));
    assert_eq!(find("ST_FIT_STOP"), Some(abi::status::FIT_STOP));
    assert_eq!(find("FILTER_HI"), Some(abi::FILTER_HI as usize));
}

#[test]
fn the_bindings_and_argument_structs_hold_the_rust_layout() {
    let (module, _) = module();
    for b in abi::BUFFERS {
        let (_, v) = global(&module, b.name);
        assert_eq!(v.binding, Some(naga::ResourceBinding { group: 0, binding: b.binding }), "{}", b.name);
        let naga::AddressSpace::Storage { access } = v.space else { panic!("{}: not a storage buffer", b.name) };
        assert_eq!(access.contains(naga::StorageAccess::STORE), !b.read_only, "{}: access {access:?}", b.name);
    }
    for a in abi::ARGS {
        let var = a.var();
        let (_, v) = global(&module, &var);
        assert_eq!(v.binding, Some(naga::ResourceBinding { group: 0, binding: abi::binding::ARGS }), "{var}");
        assert_eq!(v.space, naga::AddressSpace::Uniform, "{var}");
        let ty = &module.types[v.ty];
        assert_eq!(ty.name.as_deref(), Some(a.name));
        let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{var}: not a struct") };
        assert!(*span as usize <= 4 * abi::ARG_WORDS, "{}: {span} bytes", a.name);
        let names: Vec<&str> = members.iter().filter_map(|m| m.name.as_deref()).collect();
        assert_eq!(names, a.fields, "{}: fields", a.name);
        for (i, m) in members.iter().enumerate() {
            assert_eq!(m.offset as usize, 4 * i, "{}.{:?}: offset", a.name, m.name);
            let inner = &module.types[m.ty].inner;
            assert_eq!(*inner, naga::TypeInner::Scalar(naga::Scalar::U32), "{}.{:?}", a.name, m.name);
        }
    }
}
