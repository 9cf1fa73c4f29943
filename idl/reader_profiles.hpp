#pragma once
// Reader profiles of a process's own (implemented in idl/dds.cpp; kept out of idl/dds.hpp so that it does not
// touch every process). With a prefix set, a reader of topic T uses the data_reader profile "<prefix>T" when
// the profiles file has it, else T's own profile (idl/dds.hpp); only its history and memory: the reliability
// and durability stay T's, so the reader matches T's writers whatever a run made of them. hil-recorder sets "hil-recorder/": its readers
// keep deeper histories than the loop's consumers (deploy/dds/profiles.xml; docs/recorder.md, "Keeping up").
// Set it before the readers are made; it applies to every participant of the process.
#include <string>

namespace hil::dds {
void set_reader_profile_prefix(const std::string& prefix);
}  // namespace hil::dds
