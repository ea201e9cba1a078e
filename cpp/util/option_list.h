// Options structs are declared from X-lists: one X(type, name, default, doc) per option, so
// that its field, default and doc exist once. The struct expands a list with TC_DECLARE_OPTION;
// the Python binding expands the same list into typed attributes with these docs
// (cpp/bindings/option_class.h). A type or default holding a comma goes in parentheses.
#pragma once

#define TC_DECLARE_OPTION(type, name, default_value, doc) type name = default_value;
