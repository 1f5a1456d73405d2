# Core sources: portable C11, compiled with only core/ and port/ on the include path.
CORE_SRC := $(wildcard core/*.c) $(wildcard core/generated/*.c)
CORE_INC := -Icore -Icore/generated -Iport
